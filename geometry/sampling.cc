#include "geometry/sampling.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {

absl::StatusOr<SurfaceSamples> SampleSurface(const TriangleMesh& mesh, int64_t num_points,
                                             uint64_t seed) {
  if (num_points < 0) {
    return absl::InvalidArgumentError(absl::StrCat("num_points ", num_points, " < 0"));
  }
  if (absl::Status s = ValidateMesh(mesh); !s.ok()) return s;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (mesh.vertices[i].cwiseAbs().maxCoeff() > 1e30) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh vertex ", i, " has a coordinate beyond 1e30 (float output range)"));
    }
  }
  SurfaceSamples out;
  if (num_points == 0) return out;
  const size_t nt = mesh.triangles.size();
  std::vector<double> cumulative(nt);
  double total = 0.0;
  for (size_t t = 0; t < nt; ++t) {
    total += TriangleArea(mesh, static_cast<int>(t));
    cumulative[t] = total;
  }
  if (!(total > 0.0) || !std::isfinite(total)) {
    return absl::InvalidArgumentError(
        absl::StrCat("mesh total area ", total, " (", nt, " triangles) is zero or not finite; cannot sample"));
  }
  std::mt19937_64 rng(seed);
  out.points.reserve(num_points);
  out.triangle_index.reserve(num_points);
  for (int64_t i = 0; i < num_points; ++i) {
    const double u = UniformUnit(rng) * total;
    size_t t = static_cast<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), u) -
                                   cumulative.begin());
    if (t >= nt) t = nt - 1;
    // Skip zero-area triangles that share the cumulative value (upper_bound
    // already lands after them unless u is exactly on the boundary).
    const double r1 = std::sqrt(UniformUnit(rng));
    const double r2 = UniformUnit(rng);
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d& a = mesh.vertices[tri[0]];
    const Eigen::Vector3d& b = mesh.vertices[tri[1]];
    const Eigen::Vector3d& c = mesh.vertices[tri[2]];
    const Eigen::Vector3d p = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c;
    out.points.push_back(p.cast<float>());
    out.triangle_index.push_back(static_cast<int32_t>(t));
  }
  return out;
}

}  // namespace e2eaff::geometry
