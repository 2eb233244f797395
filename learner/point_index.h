// The CPU index computations of PointNet++ on one cloud at a time, as
// vector loops (internal header: used by point_ops.cc and its tests).
//
// Contract: the same results, bit for bit, as the scalar definitions in
// point_ops.h (FarthestPointSample, BallQuery, ThreeNN): squared distances
// are formed as ((dx*dx + dy*dy) + dz*dz) with no fused multiply-add (this
// file is compiled with -ffp-contract=off), and every selection visits
// candidates in index order with the same comparisons as the scalar loops,
// so ties and NaN coordinates resolve the same way. Points are read as
// xyz-interleaved float rows (the tensors' layout). Each call works on
// caller-owned memory only; stateless, callable from any thread.
#pragma once

#include <cstdint>

namespace e2eaff::learner::point_index {

// out[s], s in [0, S): farthest point sampling over pts[N][3] from index 0.
// Requires 1 <= S <= N.
void FarthestPoints(const float* pts, int64_t N, int64_t S, int64_t* out);

// For each of the S centres c[S][3]: out[s][0..k) = the first k indices i
// (ascending) with |pts[i] - c[s]|^2 < r2; unfilled slots repeat the first
// found index, or 0 when none is found.
void BallQuery(const float* pts, int64_t N, const float* centres, int64_t S, float r2, int64_t k, int64_t* out);

// For each of the n dense points d[n][3]: the m = min(3, S) nearest of
// sparse[S][3] (strictly nearer replaces; ties keep the lower index), their
// indices in idx[n][m] and squared distances in d2[n][m].
void NearestThree(const float* sparse, int64_t S, const float* dense, int64_t n, int64_t* idx, float* d2);

}  // namespace e2eaff::learner::point_index
