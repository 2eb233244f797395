#include "geometry/fps.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {
namespace {

// The one distance formula both variants use (fps.cc is compiled with
// -ffp-contract=off so that no FMA changes the rounding).
inline float Dist2(float ax, float ay, float az, float bx, float by, float bz) {
  const float dx = ax - bx, dy = ay - by, dz = az - bz;
  return dx * dx + dy * dy + dz * dz;
}

absl::Status CheckArgs(const Points& points, int64_t k, int64_t start) {
  const int64_t n = static_cast<int64_t>(points.size());
  if (n > std::numeric_limits<int32_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat("FPS: ", n, " points exceed int32 indices"));
  }
  if (k < 0 || k > n) {
    return absl::InvalidArgumentError(
        absl::StrCat("FPS: k = ", k, " not in [0, ", n, "] (number of points)"));
  }
  if (k > 0 && (start < 0 || start >= n)) {
    return absl::InvalidArgumentError(
        absl::StrCat("FPS: start_index ", start, " not in [0, ", n, ")"));
  }
  for (int64_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("FPS: point ", i, " is not finite"));
    }
  }
  return absl::OkStatus();
}

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kChosen = -1.0f;

}  // namespace

Points Gather(const Points& points, const std::vector<int32_t>& indices) {
  Points out;
  out.reserve(indices.size());
  for (int32_t i : indices) out.push_back(points[i]);
  return out;
}

absl::StatusOr<std::vector<int32_t>> FarthestPointSampleNaive(const Points& points, int64_t k,
                                                              int64_t start_index) {
  if (absl::Status s = CheckArgs(points, k, start_index); !s.ok()) return s;
  std::vector<int32_t> out;
  if (k == 0) return out;
  const size_t n = points.size();
  std::vector<float> mind(n, kInf);
  out.reserve(k);
  int32_t cur = static_cast<int32_t>(start_index);
  for (int64_t step = 0; step < k; ++step) {
    out.push_back(cur);
    mind[cur] = kChosen;
    if (step + 1 == k) break;
    const float px = points[cur].x(), py = points[cur].y(), pz = points[cur].z();
    float best = -2.0f;
    int32_t best_i = -1;
    for (size_t i = 0; i < n; ++i) {
      float m = mind[i];
      if (m == kChosen) continue;
      const float d = Dist2(points[i].x(), points[i].y(), points[i].z(), px, py, pz);
      if (d < m) {
        m = d;
        mind[i] = d;
      }
      if (m > best) {
        best = m;
        best_i = static_cast<int32_t>(i);
      }
    }
    cur = best_i;
  }
  return out;
}

namespace {

struct Bucket {
  int32_t begin = 0, end = 0;
  float lo[3], hi[3];
  float max_mind = kInf;
  int32_t max_orig = -1;  // original index of the point holding max_mind.
  int32_t max_pos = -1;   // its position in the sorted arrays.
};

// Median-split tree leaves over order[begin, end).
void BuildBuckets(const Points& points, std::vector<int32_t>& order, int32_t begin, int32_t end,
                  int bucket_size, std::vector<Bucket>* buckets) {
  float lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
  for (int32_t i = begin; i < end; ++i) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], points[order[i]][a]);
      hi[a] = std::max(hi[a], points[order[i]][a]);
    }
  }
  const float ext[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
  if (end - begin <= bucket_size || (ext[0] == 0 && ext[1] == 0 && ext[2] == 0)) {
    Bucket b;
    b.begin = begin;
    b.end = end;
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = lo[a];
      b.hi[a] = hi[a];
    }
    buckets->push_back(b);
    return;
  }
  const int axis = ext[0] >= ext[1] ? (ext[0] >= ext[2] ? 0 : 2) : (ext[1] >= ext[2] ? 1 : 2);
  const int32_t mid = begin + (end - begin) / 2;
  std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                   [&](int32_t a, int32_t b) {
                     const float pa = points[a][axis], pb = points[b][axis];
                     return pa < pb || (pa == pb && a < b);
                   });
  BuildBuckets(points, order, begin, mid, bucket_size, buckets);
  BuildBuckets(points, order, mid, end, bucket_size, buckets);
}

}  // namespace

absl::StatusOr<std::vector<int32_t>> FarthestPointSample(const Points& points, int64_t k,
                                                         const FpsOptions& options) {
  if (absl::Status s = CheckArgs(points, k, options.start_index); !s.ok()) return s;
  if (options.bucket_size < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("FPS: bucket_size ", options.bucket_size, " < 1"));
  }
  std::vector<int32_t> out;
  if (k == 0) return out;
  const int32_t n = static_cast<int32_t>(points.size());
  std::vector<int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<Bucket> buckets;
  BuildBuckets(points, order, 0, n, options.bucket_size, &buckets);
  // Structure-of-arrays copy in bucket order.
  std::vector<float> xs(n), ys(n), zs(n), mind(n, kInf);
  std::vector<int32_t> pos_of(n), bucket_of_pos(n);
  for (int32_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = points[order[i]];
    xs[i] = p.x();
    ys[i] = p.y();
    zs[i] = p.z();
    pos_of[order[i]] = i;
  }
  for (size_t b = 0; b < buckets.size(); ++b) {
    for (int32_t i = buckets[b].begin; i < buckets[b].end; ++i) bucket_of_pos[i] = static_cast<int32_t>(b);
  }
  // Skip a bucket when its box lower bound, shrunk by this margin, is still
  // >= its max min-distance: then no float distance can be smaller than any
  // of its min-distances (the margin covers rounding of both computations).
  constexpr float kMargin = 1.0f - 1e-5f;

  out.reserve(k);
  int32_t cur = static_cast<int32_t>(options.start_index);
  for (int64_t step = 0; step < k; ++step) {
    out.push_back(cur);
    const int32_t cur_pos = pos_of[cur];
    mind[cur_pos] = kChosen;
    if (step + 1 == k) break;
    const int32_t cur_bucket = bucket_of_pos[cur_pos];
    const float px = xs[cur_pos], py = ys[cur_pos], pz = zs[cur_pos];
    float best = -2.0f;
    int32_t best_orig = -1;
    for (size_t bi = 0; bi < buckets.size(); ++bi) {
      Bucket& b = buckets[bi];
      bool update = static_cast<int32_t>(bi) == cur_bucket;
      if (!update) {
        const float dx = std::max({b.lo[0] - px, 0.0f, px - b.hi[0]});
        const float dy = std::max({b.lo[1] - py, 0.0f, py - b.hi[1]});
        const float dz = std::max({b.lo[2] - pz, 0.0f, pz - b.hi[2]});
        const float lb = dx * dx + dy * dy + dz * dz;
        update = !(lb * kMargin >= b.max_mind);
      }
      if (update) {
        float bmax = -2.0f;
        int32_t bmax_orig = -1, bmax_pos = -1;
        for (int32_t i = b.begin; i < b.end; ++i) {
          float m = mind[i];
          if (m != kChosen) {
            const float d = Dist2(xs[i], ys[i], zs[i], px, py, pz);
            if (d < m) {
              m = d;
              mind[i] = d;
            }
          }
          const int32_t orig = order[i];
          if (m > bmax || (m == bmax && orig < bmax_orig)) {
            bmax = m;
            bmax_orig = orig;
            bmax_pos = i;
          }
        }
        b.max_mind = bmax;
        b.max_orig = bmax_orig;
        b.max_pos = bmax_pos;
      }
      if (b.max_mind > best || (b.max_mind == best && b.max_orig < best_orig)) {
        best = b.max_mind;
        best_orig = b.max_orig;
      }
    }
    cur = best_orig;
  }
  return out;
}

}  // namespace e2eaff::geometry
