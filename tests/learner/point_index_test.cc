// The vector index loops (learner/point_index.h) against the scalar
// definitions they replace, bit for bit, on clouds made to break them:
// exact ties (points on a coarse grid, duplicates), NaN coordinates, sizes
// that are not a multiple of the vector width, fewer than three candidates.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "learner/point_index.h"

namespace e2eaff::learner::point_index {
namespace {

float D2(const float* a, const float* b) {
  const float dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

std::vector<int64_t> ScalarFps(const std::vector<float>& p, int64_t N, int64_t S) {
  std::vector<float> dist(N, std::numeric_limits<float>::max());
  std::vector<int64_t> out;
  int64_t far = 0;
  for (int64_t s = 0; s < S; ++s) {
    out.push_back(far);
    float best = -1.f;
    int64_t best_i = 0;
    for (int64_t i = 0; i < N; ++i) {
      const float d = D2(&p[i * 3], &p[far * 3]);
      if (d < dist[i]) dist[i] = d;
      if (dist[i] > best) { best = dist[i]; best_i = i; }
    }
    far = best_i;
  }
  return out;
}

std::vector<int64_t> ScalarBall(const std::vector<float>& p, int64_t N, const std::vector<float>& c, int64_t S,
                                float r2, int64_t k) {
  std::vector<int64_t> out(S * k);
  for (int64_t s = 0; s < S; ++s) {
    int64_t cnt = 0;
    for (int64_t i = 0; i < N && cnt < k; ++i)
      if (D2(&p[i * 3], &c[s * 3]) < r2) out[s * k + cnt++] = i;
    for (int64_t t = cnt; t < k; ++t) out[s * k + t] = cnt > 0 ? out[s * k] : 0;
  }
  return out;
}

void ScalarThree(const std::vector<float>& sp, int64_t S, const std::vector<float>& dn, int64_t n,
                 std::vector<int64_t>* idx, std::vector<float>* d2) {
  const int64_t m = std::min<int64_t>(3, S);
  idx->assign(n * m, 0);
  d2->assign(n * m, 0.f);
  for (int64_t j = 0; j < n; ++j) {
    float bd[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                   std::numeric_limits<float>::max()};
    int64_t bi[3] = {0, 0, 0};
    for (int64_t i = 0; i < S; ++i) {
      const float d = D2(&sp[i * 3], &dn[j * 3]);
      if (d < bd[m - 1]) {
        int64_t t = m - 1;
        while (t > 0 && d < bd[t - 1]) { bd[t] = bd[t - 1]; bi[t] = bi[t - 1]; --t; }
        bd[t] = d;
        bi[t] = i;
      }
    }
    for (int64_t t = 0; t < m; ++t) { (*idx)[j * m + t] = bi[t]; (*d2)[j * m + t] = bd[t]; }
  }
}

// Points on a 4x4x4 grid of 0.25 m (many exactly equal distances), some
// duplicated, and with nan_share of them given a NaN coordinate.
std::vector<float> TieCloud(int64_t N, double nan_share, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> cell(0, 3);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<float> p(N * 3);
  for (int64_t i = 0; i < N; ++i) {
    for (int k = 0; k < 3; ++k) p[i * 3 + k] = 0.25f * cell(rng);
    if (u(rng) < nan_share) p[i * 3 + 1] = std::numeric_limits<float>::quiet_NaN();
  }
  return p;
}

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b)); }

TEST(PointIndex, EqualsTheScalarDefinitionsOnTiesNansAndOddSizes) {
  int cases = 0;
  for (int64_t N : {1, 2, 3, 5, 15, 16, 17, 33, 100, 257}) {
    for (double nan_share : {0.0, 0.1}) {
      for (uint64_t seed : {1u, 2u, 3u}) {
        SCOPED_TRACE("N=" + std::to_string(N) + " nan=" + std::to_string(nan_share) + " seed=" + std::to_string(seed));
        std::vector<float> p = TieCloud(N, nan_share, seed);
        for (int k = 0; k < 3; ++k) p[k] = 0.f;  // FPS starts at index 0: a finite start
        const int64_t S = std::max<int64_t>(1, N / 3);
        std::vector<int64_t> fps(S);
        FarthestPoints(p.data(), N, S, fps.data());
        EXPECT_EQ(fps, ScalarFps(p, N, S));

        std::vector<float> c = TieCloud(S, nan_share, seed + 10);
        for (float r : {0.2f, 0.26f, 0.5f}) {  // at 0.5, grid neighbours lie exactly on r^2 (strict: outside)
          const int64_t k = 5;
          std::vector<int64_t> ball(S * k);
          BallQuery(p.data(), N, c.data(), S, r * r, k, ball.data());
          EXPECT_EQ(ball, ScalarBall(p, N, c, S, r * r, k)) << "r=" << r;
        }
        for (int64_t Ss : {int64_t{1}, int64_t{2}, S, N}) {
          std::vector<float> sparse = TieCloud(Ss, nan_share, seed + 20);
          const int64_t m = std::min<int64_t>(3, Ss);
          std::vector<int64_t> idx(N * m), want_idx;
          std::vector<float> d2(N * m), want_d2;
          NearestThree(sparse.data(), Ss, p.data(), N, idx.data(), d2.data());
          ScalarThree(sparse, Ss, p, N, &want_idx, &want_d2);
          EXPECT_EQ(idx, want_idx) << "S=" << Ss;
          for (size_t t = 0; t < d2.size(); ++t) ASSERT_TRUE(SameBits(d2[t], want_d2[t])) << "S=" << Ss << " t=" << t;
        }
        ++cases;
      }
    }
  }
  EXPECT_EQ(cases, 60);
}

TEST(PointIndex, RandomCloudsGiveTheSameIndicesAsTheScalarDefinitions) {
  std::mt19937_64 rng(7);
  std::normal_distribution<float> g(0.f, 1.f);
  for (int64_t N : {512, 301}) {
    std::vector<float> p(N * 3);
    for (float& v : p) v = g(rng);
    const int64_t S = 128;
    std::vector<int64_t> fps(S);
    FarthestPoints(p.data(), N, S, fps.data());
    ASSERT_EQ(fps, ScalarFps(p, N, S));
    std::vector<float> c;
    for (int64_t s : fps) c.insert(c.end(), &p[s * 3], &p[s * 3] + 3);
    std::vector<int64_t> ball(S * 16);
    BallQuery(p.data(), N, c.data(), S, 0.5f * 0.5f, 16, ball.data());
    EXPECT_EQ(ball, ScalarBall(p, N, c, S, 0.25f, 16));
    std::vector<int64_t> idx(N * 3), want_idx;
    std::vector<float> d2(N * 3), want_d2;
    NearestThree(c.data(), S, p.data(), N, idx.data(), d2.data());
    ScalarThree(c, S, p, N, &want_idx, &want_d2);
    EXPECT_EQ(idx, want_idx);
    EXPECT_EQ(d2, want_d2);
  }
}

}  // namespace
}  // namespace e2eaff::learner::point_index
