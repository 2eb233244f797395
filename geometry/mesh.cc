#include "geometry/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {

Aabb ComputeAabb(const Points& points) {
  Aabb box;
  for (const auto& p : points) box.Extend(p.cast<double>());
  return box;
}

absl::Status ValidateMesh(const TriangleMesh& mesh) {
  const int64_t n = static_cast<int64_t>(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("mesh vertex ", i, " is not finite"));
    }
  }
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int c = 0; c < 3; ++c) {
      const int idx = mesh.triangles[t][c];
      if (idx < 0 || idx >= n) {
        return absl::InvalidArgumentError(absl::StrCat("mesh triangle ", t, " corner ", c,
                                                       " index ", idx, " out of range [0, ", n,
                                                       ")"));
      }
    }
  }
  return absl::OkStatus();
}

double TriangleArea(const TriangleMesh& mesh, int t) {
  const auto& tri = mesh.triangles[t];
  const Eigen::Vector3d& a = mesh.vertices[tri[0]];
  const Eigen::Vector3d& b = mesh.vertices[tri[1]];
  const Eigen::Vector3d& c = mesh.vertices[tri[2]];
  return 0.5 * (b - a).cross(c - a).norm();
}

double SurfaceArea(const TriangleMesh& mesh) {
  double area = 0.0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) area += TriangleArea(mesh, static_cast<int>(t));
  return area;
}

Aabb ComputeAabb(const TriangleMesh& mesh) {
  Aabb box;
  for (const auto& v : mesh.vertices) box.Extend(v);
  return box;
}

void AppendMesh(const TriangleMesh& src, TriangleMesh* dst) {
  const int offset = static_cast<int>(dst->vertices.size());
  dst->vertices.insert(dst->vertices.end(), src.vertices.begin(), src.vertices.end());
  dst->triangles.reserve(dst->triangles.size() + src.triangles.size());
  for (const auto& t : src.triangles) dst->triangles.push_back(t + Eigen::Vector3i::Constant(offset));
}

TriangleMesh TransformMesh(const TriangleMesh& mesh, const Eigen::Isometry3d& pose) {
  TriangleMesh out;
  out.triangles = mesh.triangles;
  out.vertices.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) out.vertices.push_back(pose * v);
  return out;
}

absl::Status CheckClosedManifold(const TriangleMesh& mesh) {
  if (mesh.triangles.empty()) return absl::FailedPreconditionError("mesh has no triangles");
  if (absl::Status s = ValidateMesh(mesh); !s.ok()) return s;
  // Directed edge (a -> b) -> count. Key packs two 32-bit indices.
  std::unordered_map<uint64_t, int> directed;
  directed.reserve(mesh.triangles.size() * 3 * 2);
  auto key = [](int a, int b) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
  };
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      return absl::FailedPreconditionError(absl::StrCat("triangle ", t, " repeats a vertex"));
    }
    for (int c = 0; c < 3; ++c) {
      const int a = tri[c], b = tri[(c + 1) % 3];
      if (++directed[key(a, b)] > 1) {
        return absl::FailedPreconditionError(
            absl::StrCat("directed edge ", a, "->", b, " used twice (triangle ", t,
                         "): inconsistent orientation or non-manifold edge"));
      }
    }
  }
  for (const auto& [k, count] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    if (directed.find(key(b, a)) == directed.end()) {
      return absl::FailedPreconditionError(
          absl::StrCat("edge ", a, "-", b, " has only one triangle (open boundary)"));
    }
  }
  return absl::OkStatus();
}

bool IsClosedManifold(const TriangleMesh& mesh) { return CheckClosedManifold(mesh).ok(); }

double SignedVolume(const TriangleMesh& mesh) {
  double v = 0.0;
  for (const auto& t : mesh.triangles) {
    v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]]));
  }
  return v / 6.0;
}

TriangleMesh MakeBoxMesh(const Eigen::Vector3d& h, const Eigen::Isometry3d& box_in_frame) {
  TriangleMesh m;
  m.vertices.reserve(8);
  // Vertex i has coordinate sign bits: x = bit0, y = bit1, z = bit2.
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                                 (i & 4) ? h.z() : -h.z());
    m.vertices.push_back(box_in_frame * corner);
  }
  // Quads listed counter-clockwise seen from outside.
  const int quads[6][4] = {
      {0, 2, 3, 1},  // -z
      {4, 5, 7, 6},  // +z
      {0, 1, 5, 4},  // -y
      {2, 6, 7, 3},  // +y
      {0, 4, 6, 2},  // -x
      {1, 3, 7, 5},  // +x
  };
  for (const auto& q : quads) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

}  // namespace e2eaff::geometry
