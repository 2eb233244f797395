#include <map>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "geometry/convex_hull.h"
#include "geometry/mesh.h"
#include "geometry/sampling.h"
#include "geometry/visibility.h"

namespace e2eaff::geometry {
namespace {

void ExpectValidHull(const std::vector<Eigen::Vector3d>& pts, const ConvexHull& hull) {
  // Closed, consistently oriented: as a mesh over the input points.
  TriangleMesh m;
  m.vertices = pts;
  m.triangles = hull.faces;
  EXPECT_TRUE(IsClosedManifold(m)) << CheckClosedManifold(m);
  // Euler characteristic V - E + F = 2 (E = 3F/2).
  const int64_t v = hull.vertices.size(), f = hull.faces.size();
  EXPECT_EQ(f % 2, 0);
  EXPECT_EQ(v - 3 * f / 2 + f, 2);
  // Every point inside every face plane (outward normals), up to tolerance.
  double scale = 0;
  for (const auto& p : pts) scale = std::max(scale, p.cwiseAbs().maxCoeff());
  for (const auto& t : hull.faces) {
    const Eigen::Vector3d n = (pts[t[1]] - pts[t[0]]).cross(pts[t[2]] - pts[t[0]]).normalized();
    for (const auto& p : pts) ASSERT_LE(n.dot(p - pts[t[0]]), 1e-9 * scale);
  }
  EXPECT_GT(SignedVolume(m), 0);
}

TEST(ConvexHullTest, RandomCubeAndSpherePoints) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<Eigen::Vector3d> pts(2000);
    for (auto& p : pts) p = Eigen::Vector3d(UniformUnit(rng), UniformUnit(rng), UniformUnit(rng)) * 2 - Eigen::Vector3d::Ones();
    absl::StatusOr<ConvexHull> h = ComputeConvexHull(pts);
    ASSERT_TRUE(h.ok()) << h.status();
    ExpectValidHull(pts, *h);
  }
  // Points on a sphere: all are hull vertices.
  std::vector<Eigen::Vector3d> sphere(500);
  for (auto& p : sphere) {
    Eigen::Vector3d d;
    do {
      d = Eigen::Vector3d(UniformUnit(rng), UniformUnit(rng), UniformUnit(rng)) * 2 - Eigen::Vector3d::Ones();
    } while (d.norm() < 0.1 || d.norm() > 1);
    p = d.normalized() * 3 + Eigen::Vector3d(10, -4, 2);
  }
  absl::StatusOr<ConvexHull> h = ComputeConvexHull(sphere);
  ASSERT_TRUE(h.ok()) << h.status();
  ExpectValidHull(sphere, *h);
  EXPECT_EQ(h->vertices.size(), sphere.size());
}

TEST(ConvexHullTest, CubeCornersWithCoplanarAndInteriorPoints) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  for (int i = 0; i <= 4; ++i) {
    for (int j = 0; j <= 4; ++j) {
      pts.emplace_back(0.25 * i, 0.25 * j, 0.0);  // on the bottom face (incl. corners again)
      pts.emplace_back(0.25 * i, 0.25 * j, 0.5);  // interior slab
    }
  }
  absl::StatusOr<ConvexHull> h = ComputeConvexHull(pts);
  ASSERT_TRUE(h.ok()) << h.status();
  ExpectValidHull(pts, *h);
  EXPECT_EQ(h->faces.size(), 12u);
  std::set<Eigen::Vector3d, bool (*)(const Eigen::Vector3d&, const Eigen::Vector3d&)> corners(
      [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
        return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
      });
  for (int32_t v : h->vertices) corners.insert(pts[v]);
  EXPECT_EQ(corners.size(), 8u);
}

TEST(ConvexHullTest, DegenerateInputIsAnError) {
  std::vector<Eigen::Vector3d> plane;
  for (int i = 0; i < 20; ++i) plane.emplace_back(i % 5, i / 5, 0);
  EXPECT_FALSE(ComputeConvexHull(plane).ok());
  EXPECT_FALSE(ComputeConvexHull({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)}).ok());
  std::vector<Eigen::Vector3d> same(10, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(ComputeConvexHull(same).ok());
  std::vector<Eigen::Vector3d> bad = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                      Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, NAN)};
  EXPECT_FALSE(ComputeConvexHull(bad).ok());
}

// A box seen from a point in front of its +x face: points on the +x face are
// kept, points on the -x (back) face dropped.
TEST(VisibilityTest, BoxFrontFaceVisibleBackFaceHidden) {
  const Eigen::Vector3d h(0.2, 0.3, 0.25);
  absl::StatusOr<SurfaceSamples> s = SampleSurface(MakeBoxMesh(h), 8000, 3);
  ASSERT_TRUE(s.ok());
  for (int i = 0; i < 200; ++i) s->points.push_back(s->points[i]);  // exact duplicates
  const Eigen::Vector3d eye(2.0, 0.1, 0.05);
  absl::StatusOr<std::vector<int32_t>> vis = VisiblePointIndices(s->points, eye);
  ASSERT_TRUE(vis.ok()) << vis.status();
  std::vector<uint8_t> is_vis(s->points.size(), 0);
  for (int32_t i : *vis) is_vis[i] = 1;
  int front = 0, front_vis = 0, back = 0, back_vis = 0;
  for (size_t i = 0; i < s->points.size(); ++i) {
    const Eigen::Vector3f& p = s->points[i];
    if (p.x() > h.x() - 1e-5) {
      ++front;
      front_vis += is_vis[i];
    } else if (p.x() < -h.x() + 1e-5) {
      ++back;
      back_vis += is_vis[i];
    }
  }
  for (int i = 0; i < 200; ++i) EXPECT_EQ(is_vis[i], is_vis[8000 + i]) << i;  // copies agree
  ASSERT_GT(front, 500);
  ASSERT_GT(back, 500);
  EXPECT_EQ(back_vis, 0);
  EXPECT_GE(front_vis, 0.95 * front) << front_vis << " of " << front;
  // Union over a second viewpoint behind the box sees the back face too.
  absl::StatusOr<std::vector<int32_t>> both =
      VisiblePointIndicesUnion(s->points, {eye, Eigen::Vector3d(-2.0, 0.1, 0.05)});
  ASSERT_TRUE(both.ok());
  EXPECT_GT(both->size(), vis->size() + 0.9 * back);
  EXPECT_TRUE(std::is_sorted(both->begin(), both->end()));
}

TEST(VisibilityTest, Errors) {
  Points p = {Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0, 1, 0),
              Eigen::Vector3f(0, 0, 1)};
  HprOptions o;
  o.radius_factor = 1.0;
  EXPECT_FALSE(VisiblePointIndices(p, Eigen::Vector3d(3, 3, 3), o).ok());
  EXPECT_TRUE(VisiblePointIndices({}, Eigen::Vector3d(3, 3, 3)).ok());
  p[1].x() = INFINITY;
  EXPECT_FALSE(VisiblePointIndices(p, Eigen::Vector3d(3, 3, 3)).ok());
}

}  // namespace
}  // namespace e2eaff::geometry
