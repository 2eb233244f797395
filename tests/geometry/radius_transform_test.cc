#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geometry/radius_count.h"
#include "geometry/sampling.h"
#include "geometry/transform.h"

namespace e2eaff::geometry {
namespace {

Points Random(int n, std::mt19937_64& rng, float scale, const Eigen::Vector3f& offset) {
  Points p(n);
  for (auto& q : p) {
    q = Eigen::Vector3f(static_cast<float>(UniformUnit(rng)), static_cast<float>(UniformUnit(rng)),
                        static_cast<float>(UniformUnit(rng))) * scale + offset;
  }
  return p;
}

TEST(RadiusCountTest, GridEqualsBruteForce) {
  std::mt19937_64 rng(11);
  for (float radius : {0.01f, 0.05f, 0.2f, 3.0f}) {
    const Points q = Random(2048, rng, 1.0f, Eigen::Vector3f(-0.5f, -0.2f, 0.3f));
    Points r = Random(512, rng, 1.2f, Eigen::Vector3f(-0.6f, -0.3f, 0.2f));
    r.insert(r.end(), q.begin(), q.begin() + 20);  // exact coincidences (distance 0)
    absl::StatusOr<std::vector<int32_t>> g = RadiusCounts(q, r, radius);
    absl::StatusOr<std::vector<int32_t>> b = RadiusCountsBruteForce(q, r, radius);
    ASSERT_TRUE(g.ok() && b.ok());
    EXPECT_EQ(*g, *b) << "radius " << radius;
    int64_t total = 0;
    for (int32_t c : *g) total += c;
    EXPECT_GT(total, 20);
  }
}

TEST(RadiusCountTest, BoundaryIsInclusiveAndErrors) {
  const Points r = {Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(0.5f, 0, 0), Eigen::Vector3f(-0.5f, 0, 0)};
  const Points q = {Eigen::Vector3f(0.25f, 0, 0), Eigen::Vector3f(10, 10, 10)};
  absl::StatusOr<std::vector<int32_t>> c = RadiusCounts(q, r, 0.25f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(*c, (std::vector<int32_t>{2, 0}));
  EXPECT_EQ(*c, *RadiusCountsBruteForce(q, r, 0.25f));
  EXPECT_FALSE(RadiusCounts(q, r, 0.f).ok());
  EXPECT_FALSE(RadiusCounts(q, r, NAN).ok());
  EXPECT_TRUE(RadiusCounts(q, {}, 0.1f).ok());
  // Huge extent relative to the radius: the grid coarsens, results stay exact.
  const Points far = {Eigen::Vector3f(1e6f, 0, 0), Eigen::Vector3f(-1e6f, 0, 0), Eigen::Vector3f(0.25f, 0, 0.001f)};
  EXPECT_EQ(*RadiusCounts(q, far, 1e-3f), *RadiusCountsBruteForce(q, far, 1e-3f));
  EXPECT_EQ((*RadiusCounts(q, far, 1e-3f))[0], 1);
  absl::StatusOr<RadiusGrid> grid = RadiusGrid::Build(r, 0.6f);
  ASSERT_TRUE(grid.ok());
  EXPECT_EQ(grid->Count(Eigen::Vector3f(0, 0, 0)), 3);
}

TEST(TransformTest, QuaternionWxyzOrderAndPoses) {
  // 90 degrees about z: (w, x, y, z) = (cos 45, 0, 0, sin 45).
  const double c = std::sqrt(0.5);
  absl::StatusOr<Eigen::Quaterniond> q = QuaternionFromWxyz(c, 0, 0, c);
  ASSERT_TRUE(q.ok());
  EXPECT_TRUE((*q * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  const auto w = QuaternionToWxyz(Eigen::Quaterniond(-c, 0, 0, -c));
  EXPECT_NEAR(w[0], c, 1e-12);
  EXPECT_NEAR(w[3], c, 1e-12);
  EXPECT_FALSE(QuaternionFromWxyz(0, 0, 0, 0).ok());
  EXPECT_FALSE(QuaternionFromWxyz(NAN, 0, 0, 1).ok());
  // Non-unit input is normalised.
  absl::StatusOr<Eigen::Isometry3d> pose = IsometryFromPosWxyz({1, 2, 3, 2 * c, 0, 0, 2 * c});
  ASSERT_TRUE(pose.ok());
  EXPECT_TRUE((*pose * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(1, 3, 3), 1e-12));
  const auto v = IsometryToPosWxyz(*pose);
  EXPECT_NEAR(v[0], 1, 1e-12);
  EXPECT_NEAR(v[3], c, 1e-12);
  EXPECT_NEAR(v[6], c, 1e-12);
  EXPECT_NEAR(RotationDistanceRad(*pose, Translation(Eigen::Vector3d(1, 2, 3))), M_PI / 2, 1e-9);
  EXPECT_NEAR(TranslationDistance(*pose, Eigen::Isometry3d::Identity()), std::sqrt(14.0), 1e-12);
}

TEST(TransformTest, PointsAndLabeledCloud) {
  const Eigen::Isometry3d obj = RotationAbout(Eigen::Vector3d(0, 0, 1), M_PI / 2);
  const Eigen::Isometry3d part = Translation(Eigen::Vector3d(0, 0, 1));
  LabeledCloud cloud;
  cloud.points = {Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(1, 0, 0)};
  cloud.on_target = {0, 1};
  Points out;
  PoseLabeledCloud(cloud, obj, part, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(out[0].isApprox(Eigen::Vector3f(0, 1, 0), 1e-6f));
  EXPECT_TRUE(out[1].isApprox(Eigen::Vector3f(1, 0, 1), 1e-6f));
  const Points moved = TransformPoints(obj, cloud.points);
  EXPECT_TRUE(moved[1].isApprox(Eigen::Vector3f(0, 1, 0), 1e-6f));
  EXPECT_TRUE(TransformPoint(part, cloud.points[0]).isApprox(Eigen::Vector3f(1, 0, 1)));
}

}  // namespace
}  // namespace e2eaff::geometry
