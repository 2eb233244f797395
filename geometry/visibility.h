// Hidden-point removal (Katz, Tal, Basri 2007: "Direct visibility of point
// sets"): which points of a cloud are visible from a viewpoint.
//
// Method: points are expressed relative to the viewpoint, spherically flipped
// about a sphere of radius R = radius_factor * max_i |p_i - viewpoint|
// (p' = p + 2 (R - |p|) p/|p|), and a point is visible iff its flipped image is
// a vertex of the convex hull of the flipped set plus the viewpoint. Larger
// radius_factor keeps more points (grazing surfaces first). Measured on a
// sampled box seen face-on: factors 3..100 keep the whole front face and no
// back or side points; 1000 adds some side (grazing) points; 1e5 is beyond
// double precision and marks back points visible - keep it <= ~1000.
// Points coinciding with the viewpoint are reported not visible; exact
// duplicates of a visible point are all reported visible.
// Units: any (metres here); viewpoint in the points' frame.
// Errors: InvalidArgument for radius_factor <= 1, non-finite input, or a cloud
// whose flipped set has no 3-D hull (fewer than 4 points, all coplanar) - the
// message of ComputeConvexHull is passed on. Empty input -> empty result.
// Cost: one hull of N+1 points, O(N log N) expected. Thread-compatible.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

struct HprOptions {
  double radius_factor = 100.0;
};

// Sorted indices of the visible points.
absl::StatusOr<std::vector<int32_t>> VisiblePointIndices(const Points& points,
                                                         const Eigen::Vector3d& viewpoint,
                                                         const HprOptions& options = {});

// Union over several viewpoints (sorted indices), as used for canonical clouds.
absl::StatusOr<std::vector<int32_t>> VisiblePointIndicesUnion(
    const Points& points, const std::vector<Eigen::Vector3d>& viewpoints,
    const HprOptions& options = {});

}  // namespace e2eaff::geometry
