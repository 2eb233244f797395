#include "learner/point_index.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <vector>

#include "platform/vector_clones.h"

namespace e2eaff::learner::point_index {
namespace {

// Loops over GCC vector types (platform/vector_clones.h): one zmm register
// on AVX-512, two ymm on AVX2, four xmm on the baseline.

constexpr int64_t kLanes = 16;
typedef float Floats __attribute__((vector_size(kLanes * sizeof(float))));
typedef int32_t Ints __attribute__((vector_size(kLanes * sizeof(int32_t))));

int64_t Padded(int64_t n) { return (n + kLanes - 1) / kLanes * kLanes; }

// Coordinates as three padded columns; padding lanes hold `pad`.
struct Columns {
  std::vector<float> x, y, z;
  Columns(const float* p, int64_t n, float pad) : x(Padded(n), pad), y(Padded(n), pad), z(Padded(n), pad) {
    for (int64_t i = 0; i < n; ++i) {
      x[i] = p[i * 3];
      y[i] = p[i * 3 + 1];
      z[i] = p[i * 3 + 2];
    }
  }
};

// Macros rather than helper functions: a vector-typed argument of a
// function compiled for the baseline would change the ABI between clones.
#define E2EAFF_LOAD(v, ptr) std::memcpy(&(v), (ptr), sizeof(v))
#define E2EAFF_SQUARED_DISTANCE(cols, i, cx, cy, cz, out)          \
  do {                                                             \
    Floats px_, py_, pz_;                                          \
    E2EAFF_LOAD(px_, (cols).x.data() + (i));                       \
    E2EAFF_LOAD(py_, (cols).y.data() + (i));                       \
    E2EAFF_LOAD(pz_, (cols).z.data() + (i));                       \
    const Floats dx_ = px_ - (cx), dy_ = py_ - (cy), dz_ = pz_ - (cz); \
    (out) = dx_ * dx_ + dy_ * dy_ + dz_ * dz_;                     \
  } while (0)

E2EAFF_VECTOR_CLONES void FarthestPointsImpl(const Columns& c, const float* pts, int64_t N, int64_t S, int64_t* out) {
  const int64_t Np = Padded(N);
  // Padding lanes hold -1, below any real distance: they are never chosen.
  std::vector<float> dist(Np, -1.f);
  std::fill(dist.begin(), dist.begin() + N, std::numeric_limits<float>::max());
  Ints lane_index;
  for (int64_t l = 0; l < kLanes; ++l) lane_index[l] = static_cast<int32_t>(l);
  int64_t far = 0;
  for (int64_t s = 0; s < S; ++s) {
    out[s] = far;
    const float cx = pts[far * 3], cy = pts[far * 3 + 1], cz = pts[far * 3 + 2];
    // Per lane: its largest distance and the first index that holds it.
    Floats best = Floats{} - 2.f;
    Ints best_i = Ints{}, idx = lane_index;
    for (int64_t i = 0; i < Np; i += kLanes) {
      Floats d, cur;
      E2EAFF_SQUARED_DISTANCE(c, i, cx, cy, cz, d);
      E2EAFF_LOAD(cur, dist.data() + i);
      cur = d < cur ? d : cur;
      std::memcpy(dist.data() + i, &cur, sizeof(cur));
      const Ints greater = cur > best;
      best = greater ? cur : best;
      best_i = greater ? idx : best_i;
      idx += static_cast<int32_t>(kLanes);
    }
    float top = best[0];
    int64_t top_i = best_i[0];
    for (int64_t l = 1; l < kLanes; ++l) {  // the first index among the lanes' maxima
      if (best[l] > top || (best[l] == top && best_i[l] < top_i)) {
        top = best[l];
        top_i = best_i[l];
      }
    }
    far = top_i;
  }
}

E2EAFF_VECTOR_CLONES void BallQueryImpl(const Columns& c, int64_t N, const float* centres, int64_t S, float r2,
                                        int64_t k, int64_t* out) {
  const int64_t Np = Padded(N);
  for (int64_t s = 0; s < S; ++s) {
    const float cx = centres[s * 3], cy = centres[s * 3 + 1], cz = centres[s * 3 + 2];
    int64_t* row = out + s * k;
    int64_t cnt = 0;
    for (int64_t i = 0; i < Np && cnt < k; i += kLanes) {
      Floats d;
      E2EAFF_SQUARED_DISTANCE(c, i, cx, cy, cz, d);  // padding is NaN: never within
      const Ints within = d < r2;
      int32_t any = 0;
      for (int64_t l = 0; l < kLanes; ++l) any |= within[l];
      if (any == 0) continue;
      for (int64_t l = 0; l < kLanes && cnt < k; ++l)
        if (within[l]) row[cnt++] = i + l;
    }
    const int64_t fill = cnt > 0 ? row[0] : 0;
    for (int64_t t = cnt; t < k; ++t) row[t] = fill;
  }
}

// The scalar definition inserts each candidate, in index order, into a
// sorted list of m on strictly smaller distance: it keeps the first m
// candidates in (distance, index) order among those below FLT_MAX. Here:
// one vector pass for the distances, then m vector passes that each take
// the smallest remaining (distance, index) and strike it out.
E2EAFF_VECTOR_CLONES void NearestThreeImpl(const Columns& c, int64_t S, const float* dense, int64_t n, int64_t* idx,
                                           float* d2) {
  const int64_t Sp = Padded(S), m = std::min<int64_t>(3, S);
  constexpr float kFar = std::numeric_limits<float>::max();
  std::vector<float> d_all(Sp);
  Ints lane_index;
  for (int64_t l = 0; l < kLanes; ++l) lane_index[l] = static_cast<int32_t>(l);
  for (int64_t j = 0; j < n; ++j) {
    const float x = dense[j * 3], y = dense[j * 3 + 1], z = dense[j * 3 + 2];
    for (int64_t i = 0; i < Sp; i += kLanes) {
      Floats d;  // the scalar definition computes sparse - dense: the same operands
      E2EAFF_SQUARED_DISTANCE(c, i, x, y, z, d);  // padding is NaN: never chosen
      std::memcpy(d_all.data() + i, &d, sizeof(d));
    }
    for (int64_t t = 0; t < m; ++t) {
      Floats best = Floats{} + kFar;  // strictly below FLT_MAX, as the scalar threshold
      Ints best_i = Ints{}, at = lane_index;
      for (int64_t i = 0; i < Sp; i += kLanes) {
        Floats d;
        E2EAFF_LOAD(d, d_all.data() + i);
        const Ints nearer = d < best;
        best = nearer ? d : best;
        best_i = nearer ? at : best_i;
        at += static_cast<int32_t>(kLanes);
      }
      float top = best[0];
      int64_t top_i = best_i[0];
      for (int64_t l = 1; l < kLanes; ++l) {
        if (best[l] < top || (best[l] == top && best_i[l] < top_i)) {
          top = best[l];
          top_i = best_i[l];
        }
      }
      if (top < kFar) {
        d_all[top_i] = std::numeric_limits<float>::quiet_NaN();  // struck out
      } else {
        top_i = 0;  // unfilled: the scalar definition's initial slot
      }
      idx[j * m + t] = top_i;
      d2[j * m + t] = top;
    }
  }
}

}  // namespace

void FarthestPoints(const float* pts, int64_t N, int64_t S, int64_t* out) {
  FarthestPointsImpl(Columns(pts, N, 0.f), pts, N, S, out);
}

void BallQuery(const float* pts, int64_t N, const float* centres, int64_t S, float r2, int64_t k, int64_t* out) {
  BallQueryImpl(Columns(pts, N, std::numeric_limits<float>::quiet_NaN()), N, centres, S, r2, k, out);
}

void NearestThree(const float* sparse, int64_t S, const float* dense, int64_t n, int64_t* idx, float* d2) {
  NearestThreeImpl(Columns(sparse, S, std::numeric_limits<float>::quiet_NaN()), S, dense, n, idx, d2);
}

}  // namespace e2eaff::learner::point_index
