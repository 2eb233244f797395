// Farthest-point sampling (FPS).
//
// Contract: returns k distinct indices into `points`. The first is
// `start_index`; each next one is the not-yet-chosen point whose squared
// distance (float arithmetic, dx*dx+dy*dy+dz*dz) to the chosen set is largest,
// ties broken by the smallest index. Deterministic: the same input gives the
// same output on every platform and for every thread count. Duplicate points
// are allowed (once all distinct points are chosen, duplicates follow in index
// order of the tie rule).
//
// FarthestPointSample is the fast exact variant: a median-split tree over the
// points whose nodes keep their bounding box and the max of the running
// min-distances below them; after each choice only subtrees whose box is
// nearer to the new point than their max are visited (others cannot change),
// and the root holds the next farthest point. It returns exactly the same
// indices as FarthestPointSampleNaive (the O(N*k) reference with a running
// min-distance array), which tests check. Single-threaded; cost is roughly
// O(N log N + k * (visited leaves * leaf_size)), far below N*k in practice
// (see docs/PERFORMANCE_geometry.md).
//
// Errors: InvalidArgument if k < 0, k > points.size(), start_index out of
// range (when k > 0), or a non-finite coordinate.
// Thread-compatible (callers may run several FPS calls on separate threads).
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

struct FpsOptions {
  int64_t start_index = 0;
  int leaf_size = 32;  // max points per tree leaf; affects speed only, not the result.
  // Kept for API compatibility (assets/ sets it): must be >= 1 and is
  // currently ignored - the tree variant runs on the calling thread (0.4 s
  // CPU for 262144 -> 65536); run independent FPS calls on separate threads
  // instead. The result never depends on it.
  int num_threads = 1;
};

absl::StatusOr<std::vector<int32_t>> FarthestPointSample(const Points& points, int64_t k,
                                                         const FpsOptions& options = {});
absl::StatusOr<std::vector<int32_t>> FarthestPointSampleNaive(const Points& points, int64_t k,
                                                              int64_t start_index = 0);

// Gathers points[indices[i]].
Points Gather(const Points& points, const std::vector<int32_t>& indices);
template <typename T>
std::vector<T> Gather(const std::vector<T>& values, const std::vector<int32_t>& indices) {
  std::vector<T> out;
  out.reserve(indices.size());
  for (int32_t i : indices) out.push_back(values[i]);
  return out;
}

}  // namespace e2eaff::geometry
