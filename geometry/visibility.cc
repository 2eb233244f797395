#include "geometry/visibility.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <unordered_set>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "geometry/convex_hull.h"

namespace e2eaff::geometry {

absl::StatusOr<std::vector<int32_t>> VisiblePointIndices(const Points& points,
                                                         const Eigen::Vector3d& viewpoint,
                                                         const HprOptions& options) {
  if (!(options.radius_factor > 1.0) || !std::isfinite(options.radius_factor)) {
    return absl::InvalidArgumentError(
        absl::StrCat("HPR radius_factor ", options.radius_factor, " must be finite and > 1"));
  }
  if (!viewpoint.allFinite()) return absl::InvalidArgumentError("HPR viewpoint is not finite");
  std::vector<int32_t> visible;
  if (points.empty()) return visible;
  const size_t n = points.size();
  std::vector<Eigen::Vector3d> rel(n);
  double max_norm = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("HPR point ", i, " is not finite"));
    }
    rel[i] = points[i].cast<double>() - viewpoint;
    max_norm = std::max(max_norm, rel[i].norm());
  }
  if (max_norm <= 0.0) return visible;  // every point is at the viewpoint.
  const double radius = options.radius_factor * max_norm;
  // Flipped points, plus the viewpoint (origin) as the last point.
  std::vector<Eigen::Vector3d> flipped(n + 1);
  std::vector<uint8_t> at_viewpoint(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const double r = rel[i].norm();
    if (r <= 0.0) {
      at_viewpoint[i] = 1;
      flipped[i] = Eigen::Vector3d::Zero();
      continue;
    }
    flipped[i] = rel[i] * ((2.0 * radius - r) / r);
  }
  flipped[n] = Eigen::Vector3d::Zero();
  absl::StatusOr<ConvexHull> hull = ComputeConvexHull(flipped);
  if (!hull.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("HPR: ", hull.status().message()));
  }
  // Exact duplicates flip to the same point and only one of them becomes a
  // hull vertex: report every copy of a visible point.
  struct KeyHash {
    size_t operator()(const std::array<uint32_t, 3>& k) const {
      return (static_cast<size_t>(k[0]) * 0x9E3779B97F4A7C15ull) ^ (static_cast<size_t>(k[1]) * 0xC2B2AE3D27D4EB4Full) ^
             (static_cast<size_t>(k[2]) * 0x165667B19E3779F9ull);
    }
  };
  auto key = [&](size_t i) {
    std::array<uint32_t, 3> k;
    std::memcpy(k.data(), points[i].data(), sizeof(k));
    return k;
  };
  std::unordered_set<std::array<uint32_t, 3>, KeyHash> visible_keys;
  visible_keys.reserve(hull->vertices.size() * 2);
  for (int32_t v : hull->vertices) {
    if (v < static_cast<int32_t>(n) && !at_viewpoint[v]) visible_keys.insert(key(v));
  }
  for (size_t i = 0; i < n; ++i) {
    if (!at_viewpoint[i] && visible_keys.count(key(i))) visible.push_back(static_cast<int32_t>(i));
  }
  return visible;
}

absl::StatusOr<std::vector<int32_t>> VisiblePointIndicesUnion(
    const Points& points, const std::vector<Eigen::Vector3d>& viewpoints,
    const HprOptions& options) {
  std::vector<uint8_t> keep(points.size(), 0);
  for (size_t v = 0; v < viewpoints.size(); ++v) {
    absl::StatusOr<std::vector<int32_t>> vis = VisiblePointIndices(points, viewpoints[v], options);
    if (!vis.ok()) {
      return absl::Status(vis.status().code(),
                          absl::StrCat("viewpoint ", v, ": ", vis.status().message()));
    }
    for (int32_t i : *vis) keep[i] = 1;
  }
  std::vector<int32_t> out;
  for (size_t i = 0; i < keep.size(); ++i) {
    if (keep[i]) out.push_back(static_cast<int32_t>(i));
  }
  return out;
}

}  // namespace e2eaff::geometry
