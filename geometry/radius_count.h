// Counting reference points within a radius of each query point.
//
// Contract: counts[i] = #{ j : |queries[i] - references[j]|^2 <= radius^2 },
// distances in float arithmetic computed the same way by both variants, so the
// grid and brute-force results are identical. RadiusCounts hashes the
// references into a uniform grid of cell size `radius` (sorted 64-bit cell
// keys, CSR layout), looking at the 27 neighbouring cells of each query.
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
  // Sorted cell keys with offsets into `sorted_points_` (CSR layout).
  std::vector<uint64_t> cell_keys_;
  std::vector<int32_t> cell_begin_;  // size cell_keys_.size() + 1
  Points sorted_points_;
};

}  // namespace e2eaff::geometry
