// Counting reference points within a radius of each query point.
//
// Contract: counts[i] = #{ j : |queries[i] - references[j]|^2 <= radius^2 },
// distances in float arithmetic computed the same way by both variants, so the
// grid and brute-force results are identical. RadiusCounts bins the
// references into a dense uniform grid over their bounding box (cell size
// `radius`, doubled until the grid has at most max(65536, 8 * references)
// cells; CSR layout) and scans the 27 cells around each query (9 contiguous
// runs of points).
// Errors: InvalidArgument for radius not finite or <= 0, or a non-finite
// coordinate. Units: metres. Thread-compatible; RadiusGrid is immutable after
// construction and safe to query from several threads.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

absl::StatusOr<std::vector<int32_t>> RadiusCounts(const Points& queries, const Points& references,
                                                  float radius);
absl::StatusOr<std::vector<int32_t>> RadiusCountsBruteForce(const Points& queries,
                                                            const Points& references, float radius);

// A reusable grid over fixed references.
class RadiusGrid {
 public:
  static absl::StatusOr<RadiusGrid> Build(const Points& references, float radius);
  int32_t Count(const Eigen::Vector3f& query) const;
  std::vector<int32_t> Counts(const Points& queries) const;
  float radius() const { return radius_; }

 private:
  RadiusGrid() = default;
  float radius_ = 0.f;
  double cell_ = 1.0, inv_cell_ = 1.0;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  int64_t dims_[3] = {0, 0, 0};
  std::vector<int32_t> cell_begin_;  // size cells + 1, x fastest
  Points sorted_points_;
};

}  // namespace e2eaff::geometry
