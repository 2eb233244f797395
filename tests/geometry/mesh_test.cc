#include "geometry/mesh.h"

#include <gtest/gtest.h>

#include "geometry/transform.h"

namespace e2eaff::geometry {
namespace {

TEST(MeshTest, BoxIsClosedWithAreaAndVolume) {
  const Eigen::Vector3d h(0.5, 1.0, 1.5);
  const Eigen::Isometry3d pose = MakeIsometry(Eigen::Vector3d(1, 2, 3),
                                              Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 1, 0).normalized())));
  const TriangleMesh box = MakeBoxMesh(h, pose);
  EXPECT_EQ(box.vertices.size(), 8u);
  EXPECT_EQ(box.triangles.size(), 12u);
  EXPECT_TRUE(IsClosedManifold(box));
  EXPECT_NEAR(SurfaceArea(box), 8 * (0.5 * 1.0 + 1.0 * 1.5 + 0.5 * 1.5), 1e-9);
  EXPECT_NEAR(SignedVolume(box), 8 * 0.5 * 1.0 * 1.5, 1e-9);  // positive: outward
  const Aabb local = ComputeAabb(MakeBoxMesh(h));
  EXPECT_TRUE(local.min.isApprox(-h));
  EXPECT_TRUE(local.max.isApprox(h));
  EXPECT_NEAR(local.Diagonal(), 2 * h.norm(), 1e-12);
}

TEST(MeshTest, ClosedManifoldRejectsOpenFlippedAndNonManifold) {
  TriangleMesh box = MakeBoxMesh(Eigen::Vector3d::Ones());
  TriangleMesh open = box;
  open.triangles.pop_back();
  EXPECT_FALSE(IsClosedManifold(open));
  EXPECT_NE(CheckClosedManifold(open).message().find("open boundary"), std::string::npos);
  TriangleMesh flipped = box;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_FALSE(IsClosedManifold(flipped));
  TriangleMesh twice = box;
  AppendMesh(box, &twice);
  EXPECT_TRUE(IsClosedManifold(twice));  // two disjoint closed boxes
  TriangleMesh shared = box;
  shared.triangles.insert(shared.triangles.end(), box.triangles.begin(), box.triangles.end());
  EXPECT_FALSE(IsClosedManifold(shared));  // every edge used four times
  EXPECT_FALSE(IsClosedManifold(TriangleMesh{}));
  TriangleMesh bad = box;
  bad.triangles[3][1] = 42;
  EXPECT_FALSE(ValidateMesh(bad).ok());
  EXPECT_FALSE(IsClosedManifold(bad));
}

TEST(MeshTest, TransformKeepsAreaAndClosedness) {
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3d(0.1, 0.2, 0.3));
  const TriangleMesh moved = TransformMesh(box, RotationAbout(Eigen::Vector3d(0, 0, 1), 1.0) *
                                                    Translation(Eigen::Vector3d(5, 0, 0)));
  EXPECT_NEAR(SurfaceArea(moved), SurfaceArea(box), 1e-12);
  EXPECT_TRUE(IsClosedManifold(moved));
  EXPECT_NEAR(SignedVolume(moved), SignedVolume(box), 1e-12);
}

}  // namespace
}  // namespace e2eaff::geometry
