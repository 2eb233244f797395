#include "geometry/convex_hull.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {
namespace {

struct Face {
  int v[3];
  int nb[3];  // nb[i]: face across edge v[i] -> v[(i+1)%3]
  Eigen::Vector3d n;
  double off = 0.0;
  std::vector<int32_t> outside;
  int32_t far = -1;
  double far_d = 0.0;
  bool alive = true;
  int visible_mark = 0;
};

class Quickhull {
 public:
  Quickhull(const std::vector<Eigen::Vector3d>& pts, double eps) : p_(pts), eps_(eps) {}

  absl::Status Run(ConvexHull* out);

 private:
  double Dist(const Face& f, int32_t i) const { return f.n.dot(p_[i]) - f.off; }
  int NewFace(int a, int b, int c) {
    Face f;
    f.v[0] = a;
    f.v[1] = b;
    f.v[2] = c;
    f.nb[0] = f.nb[1] = f.nb[2] = -1;
    Eigen::Vector3d n = (p_[b] - p_[a]).cross(p_[c] - p_[a]);
    const double len = n.norm();
    f.n = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
    f.off = f.n.dot(p_[a]);
    faces_.push_back(std::move(f));
    return static_cast<int>(faces_.size()) - 1;
  }
  // Puts point i into the outside set of the first face of `candidates` it is
  // above by more than eps; drops it otherwise (inside or on the hull).
  void Assign(int32_t i, const std::vector<int>& candidates) {
    for (int fi : candidates) {
      Face& f = faces_[fi];
      const double d = Dist(f, i);
      if (d > eps_) {
        f.outside.push_back(i);
        if (d > f.far_d) {
          f.far_d = d;
          f.far = i;
        }
        return;
      }
    }
  }

  const std::vector<Eigen::Vector3d>& p_;
  const double eps_;
  std::vector<Face> faces_;
};

absl::Status Quickhull::Run(ConvexHull* out) {
  const int32_t n = static_cast<int32_t>(p_.size());
  // Initial simplex from the extreme points.
  int32_t ext[6] = {0, 0, 0, 0, 0, 0};
  for (int32_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      if (p_[i][a] < p_[ext[2 * a]][a]) ext[2 * a] = i;
      if (p_[i][a] > p_[ext[2 * a + 1]][a]) ext[2 * a + 1] = i;
    }
  }
  int32_t i0 = ext[0], i1 = ext[1];
  double best = -1;
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      const double d = (p_[ext[a]] - p_[ext[b]]).squaredNorm();
      if (d > best) {
        best = d;
        i0 = ext[a];
        i1 = ext[b];
      }
    }
  }
  if (std::sqrt(best) <= eps_) return absl::InvalidArgumentError("convex hull: all points coincide");
  const Eigen::Vector3d dir = (p_[i1] - p_[i0]).normalized();
  int32_t i2 = -1;
  best = -1;
  for (int32_t i = 0; i < n; ++i) {
    const Eigen::Vector3d r = p_[i] - p_[i0];
    const double d = (r - r.dot(dir) * dir).norm();
    if (d > best) {
      best = d;
      i2 = i;
    }
  }
  if (best <= eps_) return absl::InvalidArgumentError("convex hull: all points are collinear");
  const Eigen::Vector3d pn = (p_[i1] - p_[i0]).cross(p_[i2] - p_[i0]).normalized();
  int32_t i3 = -1;
  best = -1;
  for (int32_t i = 0; i < n; ++i) {
    const double d = std::abs(pn.dot(p_[i] - p_[i0]));
    if (d > best) {
      best = d;
      i3 = i;
    }
  }
  if (best <= eps_) return absl::InvalidArgumentError("convex hull: all points are coplanar");
  // Orient so that i3 is below face (i0, i1, i2).
  if (pn.dot(p_[i3] - p_[i0]) > 0) std::swap(i1, i2);
  const int f0 = NewFace(i0, i1, i2);
  const int f1 = NewFace(i0, i3, i1);
  const int f2 = NewFace(i1, i3, i2);
  const int f3 = NewFace(i2, i3, i0);
  const int init[4] = {f0, f1, f2, f3};
  // Neighbours by matching reversed edges.
  for (int a : init) {
    for (int e = 0; e < 3; ++e) {
      const int u = faces_[a].v[e], w = faces_[a].v[(e + 1) % 3];
      for (int b : init) {
        if (b == a) continue;
        for (int g = 0; g < 3; ++g) {
          if (faces_[b].v[g] == w && faces_[b].v[(g + 1) % 3] == u) faces_[a].nb[e] = b;
        }
      }
    }
  }
  {
    const std::vector<int> cands(init, init + 4);
    for (int32_t i = 0; i < n; ++i) {
      if (i == i0 || i == i1 || i == i2 || i == i3) continue;
      Assign(i, cands);
    }
  }
  std::vector<int> pending(init, init + 4);
  std::vector<int> visible, stack, new_faces;
  struct HorizonEdge {
    int a, b, outside_face;
  };
  std::vector<HorizonEdge> horizon;
  std::unordered_map<int, int> by_start, by_end;
  int mark = 0;
  while (!pending.empty()) {
    const int fi = pending.back();
    pending.pop_back();
    if (!faces_[fi].alive || faces_[fi].outside.empty()) continue;
    const int32_t apex = faces_[fi].far;
    ++mark;
    visible.clear();
    horizon.clear();
    stack.assign(1, fi);
    faces_[fi].visible_mark = mark;
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      visible.push_back(f);
      for (int e = 0; e < 3; ++e) {
        const int g = faces_[f].nb[e];
        if (faces_[g].visible_mark == mark) continue;
        if (Dist(faces_[g], apex) > eps_) {
          faces_[g].visible_mark = mark;
          stack.push_back(g);
        } else {
          horizon.push_back({faces_[f].v[e], faces_[f].v[(e + 1) % 3], g});
        }
      }
    }
    // The horizon must be a simple cycle (visible region a disk).
    new_faces.clear();
    by_start.clear();
    by_end.clear();
    for (const HorizonEdge& h : horizon) {
      if (!by_start.emplace(h.a, -1).second || !by_end.emplace(h.b, -1).second) {
        return absl::InternalError(
            "convex hull: non-simple horizon (numerically degenerate input); try a larger eps");
      }
    }
    for (const HorizonEdge& h : horizon) {
      const int nf = NewFace(h.a, h.b, apex);
      faces_[nf].nb[0] = h.outside_face;
      Face& g = faces_[h.outside_face];
      for (int e = 0; e < 3; ++e) {
        if (g.v[e] == h.b && g.v[(e + 1) % 3] == h.a) g.nb[e] = nf;
      }
      by_start[h.a] = nf;
      by_end[h.b] = nf;
      new_faces.push_back(nf);
    }
    for (int nf : new_faces) {
      Face& f = faces_[nf];
      auto s = by_start.find(f.v[1]);
      auto t = by_end.find(f.v[0]);
      if (s == by_start.end() || t == by_end.end()) {
        return absl::InternalError("convex hull: open horizon (numerically degenerate input)");
      }
      f.nb[1] = s->second;  // edge v1 -> apex is shared with the face starting at v1
      f.nb[2] = t->second;  // edge apex -> v0 with the face ending at v0
    }
    for (int f : visible) {
      faces_[f].alive = false;
      std::vector<int32_t> pts = std::move(faces_[f].outside);
      faces_[f].outside.clear();
      for (int32_t i : pts) {
        if (i != apex) Assign(i, new_faces);
      }
    }
    for (int nf : new_faces) {
      if (!faces_[nf].outside.empty()) pending.push_back(nf);
    }
  }
  out->faces.clear();
  out->vertices.clear();
  for (const Face& f : faces_) {
    if (!f.alive) continue;
    out->faces.emplace_back(f.v[0], f.v[1], f.v[2]);
    for (int c = 0; c < 3; ++c) out->vertices.push_back(f.v[c]);
  }
  std::sort(out->vertices.begin(), out->vertices.end());
  out->vertices.erase(std::unique(out->vertices.begin(), out->vertices.end()), out->vertices.end());
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ConvexHull> ComputeConvexHull(const std::vector<Eigen::Vector3d>& points,
                                             const ConvexHullOptions& options) {
  if (points.size() < 4) {
    return absl::InvalidArgumentError(
        absl::StrCat("convex hull needs at least 4 points, got ", points.size()));
  }
  if (points.size() > static_cast<size_t>(INT32_MAX / 2)) {
    return absl::InvalidArgumentError("convex hull: too many points");
  }
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("convex hull: point ", i, " is not finite"));
    }
    lo = lo.cwiseMin(points[i]);
    hi = hi.cwiseMax(points[i]);
  }
  // Work relative to the box centre (better conditioned planes).
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  std::vector<Eigen::Vector3d> shifted(points.size());
  for (size_t i = 0; i < points.size(); ++i) shifted[i] = points[i] - centre;
  const double scale = (hi - lo).sum();
  const double eps = options.eps >= 0 ? options.eps : 1e-11 * scale;
  Quickhull qh(shifted, eps);
  ConvexHull hull;
  if (absl::Status s = qh.Run(&hull); !s.ok()) return s;
  return hull;
}

}  // namespace e2eaff::geometry
