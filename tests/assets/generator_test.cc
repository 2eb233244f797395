// Procedural cabinet generator: every subcategory over many seeds yields
// objects the loader accepts, with one target joint of the right type and
// limits, the handle on the target, no interpenetrating parts, closed meshes,
// and deterministic bytes.
#include <filesystem>
#include <set>

#include <gtest/gtest.h>

#include "assets/cabinet_generator.h"
#include "assets/partnet_loader.h"
#include "assets/subcategory.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"
#include "test_util.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
using testing::FreshDir;

constexpr int kSeeds = 40;

TEST(GeneratorTest, EverySubcategoryManySeedsLoadsWithOneValidTarget) {
  const std::string root = FreshDir("gen_many");
  const GeneratorConfig config;
  std::map<Subcategory, std::set<std::string>> handle_kinds;
  for (Subcategory sub : kGeneratedSubcategories) {
    const bool door = FamilyOf(sub) == TaskFamily::kDoor;
    for (int seed = 0; seed < kSeeds; ++seed) {
      SCOPED_TRACE(SubcategoryName(sub) + " seed " + std::to_string(seed));
      const std::string name = SubcategoryName(sub) + "_" + std::to_string(seed);
      absl::StatusOr<GeneratedObject> obj = GenerateCabinet(sub, seed, name, config);
      ASSERT_TRUE(obj.ok()) << obj.status();
      std::string pair;
      EXPECT_LE(MaxInterPartPenetration(*obj, &pair), 1e-9) << pair;

      // Exactly one target part, of the right kind, carrying its handle.
      int targets = 0;
      for (const GenPart& p : obj->parts) {
        if (p.link != obj->target_link) continue;
        ++targets;
        EXPECT_FALSE(p.is_static);
        EXPECT_EQ(p.joint_kind, door ? JointKind::kRevolute : JointKind::kPrismatic);
        handle_kinds[sub].insert(HandleKindName(p.handle));
        int handle_boxes = 0;
        for (const GenBox& b : p.boxes) handle_boxes += b.is_handle;
        EXPECT_EQ(handle_boxes, p.handle == HandleKind::kNone ? 0 : 1);
        for (const GenBox& b : p.boxes) {
          if (b.name == "handle_bar") {
            // A finger (2 cm) can hook behind the bar: 30-45 mm gap to the panel.
            const double gap = b.center_in_object.x() - b.half_extents_m.x();
            EXPECT_GE(gap, 0.030 - 1e-9);
            EXPECT_LE(gap, 0.045 + 1e-9);
            EXPECT_GE(2 * b.half_extents_m.maxCoeff(), 0.06 - 1e-9);
            EXPECT_LE(b.center_in_object.z(), config.max_handle_height_m + 1e-9);
          }
        }
      }
      EXPECT_EQ(targets, 1);
      // Handles (everything in front of x = 0) stay within their panel's face.
      for (const GenPart& p : obj->parts) {
        if (p.is_static) continue;
        const GenBox& panel = p.boxes[0];
        const Eigen::Vector3d lo = panel.center_in_object - panel.half_extents_m;
        const Eigen::Vector3d hi = panel.center_in_object + panel.half_extents_m;
        for (const GenBox& b : p.boxes) {
          EXPECT_TRUE((b.half_extents_m.array() > 0.004).all()) << p.link << "/" << b.name;
          if (b.center_in_object.x() <= 0) continue;
          const Eigen::Vector3d blo = b.center_in_object - b.half_extents_m;
          const Eigen::Vector3d bhi = b.center_in_object + b.half_extents_m;
          EXPECT_GE(blo.x(), hi.x() - 1e-9) << p.link << "/" << b.name;
          for (int a = 1; a < 3; ++a) {
            EXPECT_GE(blo[a], lo[a] - 1e-9) << p.link << "/" << b.name << " axis " << a;
            EXPECT_LE(bhi[a], hi[a] + 1e-9) << p.link << "/" << b.name << " axis " << a;
          }
        }
      }

      const std::string dir = root + "/" + name;
      ASSERT_TRUE(WriteGeneratedObject(*obj, dir).ok());
      absl::StatusOr<ObjectLoadResult> all = LoadPartNetObject(dir);
      ASSERT_TRUE(all.ok()) << all.status();
      EXPECT_TRUE(all->problems.empty());
      LoaderOptions lo;
      lo.only_link = obj->target_link;
      absl::StatusOr<ObjectLoadResult> r = LoadPartNetObject(dir, lo);
      ASSERT_TRUE(r.ok()) << r.status();
      ASSERT_EQ(r->objects.size(), 1u);
      const TaskObject& t = r->objects[0];
      EXPECT_EQ(t.subcategory, sub);
      EXPECT_EQ(t.target_link, obj->target_link);
      EXPECT_EQ(t.joint_kind, door ? JointKind::kRevolute : JointKind::kPrismatic);
      if (door) {
        EXPECT_NEAR(t.q_open_limit, 1.57, 1e-9);
      } else {
        EXPECT_GT(t.q_open_limit, 0.15);
        EXPECT_LE(t.q_open_limit, 0.40 + 1e-9);
      }
      // Dimensions (carcass, without handles) in the expected range; stands on
      // z = 0 with the front at x = 0.
      EXPECT_NEAR(t.bounds_min_in_object.z(), 0.0, 1e-6);
      const double height = t.bounds_max_in_object.z();
      EXPECT_GE(height, 0.40 - 1e-6);
      EXPECT_LE(height, 1.20 + 1e-6);
      const double width = t.bounds_max_in_object.y() - t.bounds_min_in_object.y();
      EXPECT_GE(width, 0.30 - 1e-6);
      EXPECT_LE(width, 1.00 + 1e-6);
      EXPECT_LT(t.bounds_max_in_object.x(), 0.08);
      // The handle, when present, is on the target and within reach height.
      EXPECT_EQ(t.has_handle, obj->parts[std::stoi(obj->target_link.substr(5))].handle != HandleKind::kNone);
      if (t.has_handle) {
        const Eigen::Vector3d h = t.PartInObject(0.0) * t.handle_in_part;
        EXPECT_GT(h.x(), 0.0);  // in front of the panel
        EXPECT_LE(h.z(), config.max_handle_height_m + 1e-6);
        EXPECT_GT(t.handle_in_part.norm(), 0.0);
      }
      // Target boxes live in the part frame: at q = 0 they are in front of the carcass.
      ASSERT_FALSE(t.target.boxes.empty());
      ASSERT_FALSE(t.body.boxes.empty());
      // Opening moves the part out of the front (+x); the part frame is the joint frame.
      const Eigen::Isometry3d closed = t.PartInObject(0.0);
      const Eigen::Isometry3d open = t.PartInObject(door ? 0.6 : 0.1);
      Eigen::Vector3d far = Eigen::Vector3d::Zero();  // the target point farthest from the joint
      for (const PartMesh& m : t.target.meshes) {
        for (const Eigen::Vector3d& v : m.vertices) {
          if (v.norm() > far.norm()) far = v;
        }
      }
      EXPECT_GT((open * far).x(), (closed * far).x() + 0.05);
      if (door) {
        // PartNet convention: hinge axis along the part's y, open_dir its sign.
        EXPECT_NEAR(std::abs(t.joint_axis.y()), 1.0, 1e-9);
        EXPECT_EQ(t.open_dir, t.joint_axis.y() > 0 ? 1.0 : -1.0);
        const bool left = sub == Subcategory::kOneDoorLeft || sub == Subcategory::kTwoDoorLeft;
        // A left door hinges on the -y side of the object.
        EXPECT_EQ(closed.translation().y() < 0, left);
      } else {
        EXPECT_EQ(t.open_dir, 1.0);
        EXPECT_TRUE(((open.translation() - closed.translation()) - Eigen::Vector3d(0.1, 0, 0)).norm() < 1e-9);
      }
      // Every mesh file is a closed manifold (the simulator's mesh contact needs it).
      for (const auto& e : fs::directory_iterator(dir + "/textured_objs")) {
        absl::StatusOr<geometry::ObjModel> m = geometry::ReadObjFile(e.path().string());
        ASSERT_TRUE(m.ok()) << m.status();
        EXPECT_TRUE(geometry::IsClosedManifold(m->Merged())) << e.path();
      }
    }
  }
  // Handle kinds vary: every subcategory shows at least two kinds over the seeds.
  for (const auto& [sub, kinds] : handle_kinds) EXPECT_GE(kinds.size(), 2u) << SubcategoryName(sub);
}

TEST(GeneratorTest, SameSeedSameBytesDifferentSeedDifferentObject) {
  const std::string root = FreshDir("gen_det");
  for (Subcategory sub : kGeneratedSubcategories) {
    auto a = GenerateCabinet(sub, 42, "obj");
    auto b = GenerateCabinet(sub, 42, "obj");
    auto c = GenerateCabinet(sub, 43, "obj");
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    ASSERT_TRUE(WriteGeneratedObject(*a, root + "/a/obj").ok());
    ASSERT_TRUE(WriteGeneratedObject(*b, root + "/b/obj").ok());
    ASSERT_TRUE(WriteGeneratedObject(*c, root + "/c/obj").ok());
    EXPECT_EQ(testing::HashTree(root + "/a"), testing::HashTree(root + "/b"));
    EXPECT_NE(testing::HashTree(root + "/a"), testing::HashTree(root + "/c"));
    fs::remove_all(root + "/a");
    fs::remove_all(root + "/b");
    fs::remove_all(root + "/c");
  }
}

TEST(GeneratorTest, ConfigFromJsonRejectsUnknownKeysAndBadRanges) {
  EXPECT_TRUE(GeneratorConfig::FromJson(nlohmann::json::object()).ok());
  auto ok = GeneratorConfig::FromJson({{"height_max_m", 1.0}});
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->height_max_m, 1.0);
  auto unknown = GeneratorConfig::FromJson({{"heigth_max_m", 1.0}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("heigth_max_m"), std::string::npos);
  auto bad = GeneratorConfig::FromJson({{"height_min_m", 1.5}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("height"), std::string::npos);
  auto type = GeneratorConfig::FromJson({{"max_shelves", "three"}});
  ASSERT_FALSE(type.ok());
  EXPECT_NE(type.status().message().find("max_shelves"), std::string::npos);
  EXPECT_FALSE(GenerateCabinet(Subcategory::kUnknown, 1, "x").ok());
}

}  // namespace
}  // namespace e2eaff::assets
