#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geometry/fps.h"
#include "geometry/sampling.h"

namespace e2eaff::geometry {
namespace {

Points RandomPoints(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Points p(n);
  for (auto& q : p) {
    q = Eigen::Vector3f(static_cast<float>(UniformUnit(rng)), static_cast<float>(UniformUnit(rng)),
                        static_cast<float>(UniformUnit(rng)) * 0.5f);
  }
  return p;
}

TEST(SamplingTest, CountsProportionalToAreaAndPointsOnSurface) {
  // Box A (area 6 * 1 = 6) and box B (half extents 1,1,1: area 24), far apart.
  TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3d::Constant(0.5));
  AppendMesh(MakeBoxMesh(Eigen::Vector3d::Ones(), Eigen::Isometry3d(Eigen::Translation3d(10, 0, 0))), &mesh);
  const int n = 60000;
  absl::StatusOr<SurfaceSamples> s = SampleSurface(mesh, n, 7);
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->points.size(), static_cast<size_t>(n));
  int in_a = 0;
  for (size_t i = 0; i < s->points.size(); ++i) {
    const Eigen::Vector3f& p = s->points[i];
    const bool a = p.x() < 5;
    in_a += a;
    const Eigen::Vector3f c = a ? Eigen::Vector3f::Zero() : Eigen::Vector3f(10, 0, 0);
    const float h = a ? 0.5f : 1.0f;
    const Eigen::Vector3f d = (p - c).cwiseAbs();
    // On the surface: max |coordinate| equals the half extent, others within.
    EXPECT_NEAR(d.maxCoeff(), h, 1e-5f);
    EXPECT_LE(d.maxCoeff(), h + 1e-5f);
    EXPECT_EQ(s->triangle_index[i] < 12, a);  // triangle belongs to the right box
  }
  // Expected fraction 6/30 = 0.2; binomial sd = sqrt(n*0.2*0.8) ~ 98.
  EXPECT_NEAR(in_a, 0.2 * n, 5 * 98);
  // Faces of one box get equal shares (each face has 1/6 of the area).
  std::vector<int> per_face(12, 0);
  for (int32_t t : s->triangle_index) per_face[t / 2]++;
  for (int f = 0; f < 6; ++f) EXPECT_NEAR(per_face[f], n * 0.2 / 6, 5 * std::sqrt(n * 0.2 / 6));
}

TEST(SamplingTest, DeterministicAndUniformWithinATriangle) {
  TriangleMesh tri;
  tri.vertices = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)};
  tri.triangles = {Eigen::Vector3i(0, 1, 2)};
  absl::StatusOr<SurfaceSamples> a = SampleSurface(tri, 20000, 42);
  absl::StatusOr<SurfaceSamples> b = SampleSurface(tri, 20000, 42);
  absl::StatusOr<SurfaceSamples> c = SampleSurface(tri, 20000, 43);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->points, b->points);
  EXPECT_NE(a->points, c->points);
  // Uniform on the triangle: the mean is the centroid; P(x + y < 0.5) = 1/4.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int small = 0;
  for (const auto& p : a->points) {
    EXPECT_GE(p.x(), 0);
    EXPECT_GE(p.y(), 0);
    EXPECT_LE(p.x() + p.y(), 1.0f + 1e-6f);
    mean += p.cast<double>();
    small += p.x() + p.y() < 0.5f;
  }
  mean /= 20000;
  EXPECT_NEAR(mean.x(), 1.0 / 3, 0.01);
  EXPECT_NEAR(mean.y(), 1.0 / 3, 0.01);
  EXPECT_NEAR(small / 20000.0, 0.25, 0.015);
}

TEST(SamplingTest, Errors) {
  TriangleMesh flat;
  flat.vertices = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(2, 0, 0)};
  flat.triangles = {Eigen::Vector3i(0, 1, 2)};
  EXPECT_FALSE(SampleSurface(flat, 10, 1).ok());
  EXPECT_TRUE(SampleSurface(flat, 0, 1).ok());
  EXPECT_FALSE(SampleSurface(MakeBoxMesh(Eigen::Vector3d::Ones()), -1, 1).ok());
  flat.triangles[0][2] = 3;
  EXPECT_FALSE(SampleSurface(flat, 10, 1).ok());
}

TEST(FpsTest, FastEqualsNaiveExactly) {
  for (uint64_t seed : {1, 2, 3}) {
    Points p = RandomPoints(5000, seed);
    // Duplicates and a cluster to exercise ties.
    for (int i = 0; i < 50; ++i) p.push_back(p[i]);
    for (int i = 0; i < 100; ++i) p.emplace_back(0.5f, 0.5f, 0.25f);
    for (int64_t start : {int64_t{0}, int64_t{4999}, int64_t{5100}}) {
      absl::StatusOr<std::vector<int32_t>> naive = FarthestPointSampleNaive(p, 1200, start);
      FpsOptions opt;
      opt.start_index = start;
      opt.leaf_size = 4 << seed;
      absl::StatusOr<std::vector<int32_t>> fast = FarthestPointSample(p, 1200, opt);
      ASSERT_TRUE(naive.ok() && fast.ok());
      EXPECT_EQ(*naive, *fast) << "seed " << seed << " start " << start;
      EXPECT_EQ((*fast)[0], start);
    }
  }
}

TEST(FpsTest, AllPointsIncludingDuplicatesAreDistinctIndices) {
  Points p = {Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(1, 0, 0),
              Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0.5f, 0, 0)};
  absl::StatusOr<std::vector<int32_t>> f = FarthestPointSample(p, 5, {});
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, (std::vector<int32_t>{0, 2, 4, 1, 3}));
  EXPECT_EQ(*FarthestPointSampleNaive(p, 5, 0), *f);
}

// Covering radius of the FPS subset is within 2x of the optimal k-centre
// radius (Gonzalez), checked against a regular grid whose optimum we know.
TEST(FpsTest, CoveringRadiusOnAGrid) {
  const int g = 40;  // 40 x 40 grid with spacing 1 in the plane z = 0
  Points p;
  for (int i = 0; i < g; ++i) {
    for (int j = 0; j < g; ++j) p.emplace_back(static_cast<float>(i), static_cast<float>(j), 0.f);
  }
  // k = 100 centres: a 10 x 10 sub-grid of spacing 4 covers with radius
  // sqrt(1.5^2 + 1.5^2) ~ 2.12, so the optimum r* <= 2.12 and FPS <= 2 r*.
  absl::StatusOr<std::vector<int32_t>> f = FarthestPointSample(p, 100, {});
  ASSERT_TRUE(f.ok());
  double cover = 0;
  for (const auto& q : p) {
    double best = 1e9;
    for (int32_t i : *f) best = std::min(best, static_cast<double>((p[i] - q).norm()));
    cover = std::max(cover, best);
  }
  EXPECT_LE(cover, 2 * 2.1214);
  // And it is not trivially small: 100 centres cannot cover 1600 cells with r < 2.
  EXPECT_GE(cover, 2.0);
  // Pairwise separation of chosen centres >= covering radius (FPS property).
  for (size_t a = 0; a < f->size(); ++a) {
    for (size_t b = a + 1; b < f->size(); ++b) {
      EXPECT_GE((p[(*f)[a]] - p[(*f)[b]]).norm() + 1e-5, cover);
    }
  }
}

TEST(FpsTest, Errors) {
  Points p = RandomPoints(10, 1);
  EXPECT_FALSE(FarthestPointSample(p, 11, {}).ok());
  EXPECT_FALSE(FarthestPointSample(p, -1, {}).ok());
  FpsOptions o;
  o.start_index = 10;
  EXPECT_FALSE(FarthestPointSample(p, 3, o).ok());
  EXPECT_TRUE(FarthestPointSample(p, 0, o).ok());
  p[3].y() = std::nanf("");
  EXPECT_FALSE(FarthestPointSample(p, 3, {}).ok());
  EXPECT_FALSE(FarthestPointSampleNaive(p, 3, 0).ok());
}

}  // namespace
}  // namespace e2eaff::geometry
