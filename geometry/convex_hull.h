// 3-D convex hull (quickhull with per-face conflict lists), own implementation.
//
// Contract: faces are triangles of input indices, oriented counter-clockwise
// seen from outside; together they form a closed 2-manifold (Euler
// characteristic V - E + F = 2). Coplanar faces are left triangulated. A point
// within `eps` of the hull surface (eps = 1e-11 * scale unless given, scale =
// sum of the coordinate ranges) is not added as a vertex, so near-coplanar and
// interior points are never hull vertices; every input point lies inside the
// hull or within eps of it. Double arithmetic.
// Errors: InvalidArgument for fewer than 4 points, non-finite coordinates, or
// all points (nearly) coplanar / collinear / coincident.
// Thread-compatible.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace e2eaff::geometry {

struct ConvexHull {
  std::vector<Eigen::Vector3i> faces;  // indices into the input points.
  std::vector<int32_t> vertices;       // sorted distinct input indices used by faces.
};

struct ConvexHullOptions {
  double eps = -1.0;  // < 0: automatic (see above).
};

absl::StatusOr<ConvexHull> ComputeConvexHull(const std::vector<Eigen::Vector3d>& points,
                                             const ConvexHullOptions& options = {});

}  // namespace e2eaff::geometry
