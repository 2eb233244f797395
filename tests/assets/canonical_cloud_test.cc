// Canonical clouds: point count, mask, frames (target points inside the
// target boxes in the part frame), hidden faces removed, cache hit / rebuild.
#include <filesystem>

#include <gtest/gtest.h>

#include "assets/cabinet_generator.h"
#include "assets/canonical_cloud.h"
#include "assets/content_hash.h"
#include "assets/subcategory.h"
#include "assets/partnet_loader.h"
#include "test_util.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
using testing::FreshDir;

// Smaller sampling than the method's (8192*32 -> 65536) to keep the test fast;
// the final size is the method's 8192. bench/assets measures the full sizes.
CanonicalCloudConfig TestConfig() {
  CanonicalCloudConfig c;
  c.samples_per_part = 8192 * 4;
  c.fps_points = 49152;
  c.num_points = 8192;
  return c;
}

bool InsideBox(const CollisionBox& b, const Eigen::Vector3d& p, double tol) {
  const Eigen::Vector3d local = b.box_in_frame.inverse() * p;
  return (local.cwiseAbs() - b.half_extents_m).maxCoeff() <= tol;
}

TaskObject LoadTarget(const std::string& dir, const GeneratedObject& g) {
  LoaderOptions lo;
  lo.only_link = g.target_link;
  auto r = LoadPartNetObject(dir, lo);
  EXPECT_TRUE(r.ok()) << r.status();
  return r->objects.at(0);
}

TEST(CanonicalCloudTest, PointsMaskFramesAndNoHiddenPoints) {
  const std::string root = FreshDir("cloud");
  for (Subcategory sub : {Subcategory::kOneDoorRight, Subcategory::kDrawerWithDoor}) {
    SCOPED_TRACE(SubcategoryName(sub));
    auto g = GenerateCabinet(sub, 5, "c");
    ASSERT_TRUE(g.ok());
    const std::string dir = root + "/" + SubcategoryName(sub);
    ASSERT_TRUE(WriteGeneratedObject(*g, dir).ok());
    const TaskObject t = LoadTarget(dir, *g);
    auto cloud = BuildCanonicalCloud(t, TestConfig());
    ASSERT_TRUE(cloud.ok()) << cloud.status();
    ASSERT_EQ(cloud->points.size(), 8192u);
    ASSERT_EQ(cloud->on_target.size(), 8192u);
    int n_target = 0;
    const double depth = g->parameters["outer_m"]["depth"].get<double>();
    const double back_t = g->parameters["back_thickness_m"].get<double>();
    const double t_panel = g->parameters["panel_thickness_m"].get<double>();
    const double width = g->parameters["outer_m"]["width"].get<double>();
    const double height = g->parameters["outer_m"]["height"].get<double>();
    const double plinth = g->parameters["plinth_m"].get<double>();
    int interior = 0, back = 0, bottom = 0;
    for (size_t i = 0; i < cloud->points.size(); ++i) {
      const Eigen::Vector3d p = cloud->points[i].cast<double>();
      if (cloud->on_target[i]) {
        ++n_target;
        // Target points are in the part frame: inside one of the target boxes.
        bool inside = false;
        for (const CollisionBox& b : t.target.boxes) inside |= InsideBox(b, p, 1e-4);
        EXPECT_TRUE(inside) << p.transpose();
        continue;
      }
      bool inside = false;
      for (const CollisionBox& b : t.body.boxes) inside |= InsideBox(b, p, 1e-4);
      EXPECT_TRUE(inside) << p.transpose();
      // Hidden surfaces: the rear face of the back panel, the underside, and
      // anything inside the closed carcass (shelves, inner faces, drawer boxes).
      // Hidden-point removal keeps points within a few mm of a silhouette
      // edge (the rim of a visible face); points farther than kEdge from any
      // such edge on the rear face or the underside must be gone.
      constexpr double kEdge = 0.015;
      const bool away_from_sides = std::abs(p.y()) < width / 2 - kEdge;
      if (p.x() < -depth + 1e-4 && away_from_sides && p.z() > kEdge && p.z() < height - kEdge) ++back;
      if (p.z() < 1e-4 && away_from_sides && p.x() < -0.02 - kEdge && p.x() > -depth + kEdge) ++bottom;
      if (p.x() > -depth + back_t + 0.01 && p.x() < -0.04 && std::abs(p.y()) < width / 2 - t_panel - 0.01 &&
          p.z() > plinth + t_panel + 0.01 && p.z() < height - t_panel - 0.01) {
        ++interior;
      }
    }
    EXPECT_GT(n_target, 200);
    EXPECT_LT(n_target, 8192);
    EXPECT_EQ(back, 0);
    EXPECT_EQ(bottom, 0);
    EXPECT_EQ(interior, 0);
    // Deterministic.
    auto again = BuildCanonicalCloud(t, TestConfig());
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(again->points, cloud->points);
    EXPECT_EQ(again->on_target, cloud->on_target);
  }
}

TEST(CanonicalCloudTest, CacheHitsAndIsRebuiltWhenTheAssetOrParametersChange) {
  const std::string root = FreshDir("cloud_cache");
  auto g = GenerateCabinet(Subcategory::kDrawerNoDoor, 9, "d");
  ASSERT_TRUE(g.ok());
  const std::string dir = root + "/d";
  ASSERT_TRUE(WriteGeneratedObject(*g, dir).ok());
  const std::string cache = root + "/cache";
  TaskObject t = LoadTarget(dir, *g);
  CloudCacheStatus s1, s2, s3, s4, s5;
  auto c1 = GetCanonicalCloud(t, TestConfig(), cache, &s1);
  ASSERT_TRUE(c1.ok()) << c1.status();
  EXPECT_FALSE(s1.hit);
  EXPECT_TRUE(fs::exists(s1.path));
  auto c2 = GetCanonicalCloud(t, TestConfig(), cache, &s2);
  ASSERT_TRUE(c2.ok());
  EXPECT_TRUE(s2.hit);
  EXPECT_EQ(c1->points, c2->points);
  EXPECT_EQ(c1->on_target, c2->on_target);
  // A corrupted cache file is detected (checksum) and rebuilt.
  {
    auto bytes = ReadFileToString(s1.path);
    std::string b = *bytes;
    b[b.size() - 20] ^= 0x5a;
    ASSERT_TRUE(WriteStringToFile(s1.path, b).ok());
  }
  auto c3 = GetCanonicalCloud(t, TestConfig(), cache, &s3);
  ASSERT_TRUE(c3.ok());
  EXPECT_FALSE(s3.hit);
  EXPECT_NE(s3.miss_reason.find("checksum"), std::string::npos) << s3.miss_reason;
  EXPECT_EQ(c3->points, c1->points);
  // The asset changes (the drawer front moves 1 cm): new content hash, rebuilt cloud.
  {
    const std::string target = g->target_link;
    for (GenPart& p : g->parts) {
      if (p.link != target) continue;
      for (GenBox& b : p.boxes) b.center_in_object.y() += 0.0;
      p.boxes[0].half_extents_m.z() -= 0.01;
    }
    ASSERT_TRUE(WriteGeneratedObject(*g, dir).ok());
  }
  TaskObject changed = LoadTarget(dir, *g);
  EXPECT_NE(changed.content_hash, t.content_hash);
  auto c4 = GetCanonicalCloud(changed, TestConfig(), cache, &s4);
  ASSERT_TRUE(c4.ok());
  EXPECT_FALSE(s4.hit);
  EXPECT_NE(c4->points, c1->points);
  EXPECT_NE(s4.path, s1.path);
  // Other parameters: a different entry.
  CanonicalCloudConfig other = TestConfig();
  other.seed = 1;
  auto c5 = GetCanonicalCloud(changed, other, cache, &s5);
  ASSERT_TRUE(c5.ok());
  EXPECT_FALSE(s5.hit);
  // Thread count is not part of the key.
  CanonicalCloudConfig threads = TestConfig();
  threads.num_threads = 2;
  EXPECT_EQ(CanonicalCloudKey(changed, threads), CanonicalCloudKey(changed, TestConfig()));
}

TEST(CanonicalCloudTest, ConfigFromJsonDefaultsAreTheMethodsAndBadValuesAreNamed) {
  auto c = CanonicalCloudConfig::FromJson(nlohmann::json::object());
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->samples_per_part, 8192 * 32);
  EXPECT_EQ(c->fps_points, 65536);
  EXPECT_EQ(c->num_points, 8192);
  auto bad = CanonicalCloudConfig::FromJson({{"num_points", 100000}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("num_points"), std::string::npos);
  auto unknown = CanonicalCloudConfig::FromJson({{"points", 1}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("'points'"), std::string::npos);
}

}  // namespace
}  // namespace e2eaff::assets
