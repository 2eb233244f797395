// PartNet-Mobility loader: a hand-written PartNet-style object (y-up links,
// rpy on the base joint, a door closed at its upper limit, a drawer, a handle
// visual), and deliberately broken copies of generated objects: the reason
// names the problem and the other objects still load.
#include <filesystem>
#include <fstream>
#include <regex>

#include <gtest/gtest.h>

#include "assets/cabinet_generator.h"
#include "assets/catalogue.h"
#include "assets/content_hash.h"
#include "assets/partnet_loader.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"
#include "test_util.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
using testing::FreshDir;

void WriteFile(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(WriteStringToFile(path, text).ok());
}

void WriteBox(const std::string& path, const Eigen::Vector3d& center, const Eigen::Vector3d& half) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = center;
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(geometry::WriteObjFile(path, geometry::MakeBoxMesh(half, pose), "box").ok());
}

// A PartNet-Mobility-like object in raw y-up coordinates: body box, a door
// hinged about raw -y with limits [-1.57, 0] (closed at the upper limit), a
// handle visual on the door, and a drawer sliding along raw z.
std::string MakePartNetStyleObject(const std::string& root) {
  const std::string dir = root + "/1234";
  // raw frame: x = -y_obj, y = z_obj, z = -x_obj. Body occupies raw
  // x in [-0.5,0.5], y in [0,1], z in [0,0.6] (front at raw z = 0).
  WriteBox(dir + "/textured_objs/original-1.obj", {0, 0.5, 0.3}, {0.5, 0.5, 0.3});
  // Door mesh in the link frame, which (as in PartNet) equals the body frame
  // minus the joint origin: joint at raw (0.45, 0, -0.01); door panel spans
  // raw x in [-0.45, 0.45] -> link x in [-0.9, 0], z in [-0.02, 0] -> link [-0.01, 0.01].
  WriteBox(dir + "/textured_objs/original-2.obj", {-0.45, 0.5, 0.0}, {0.45, 0.45, 0.01});
  WriteBox(dir + "/textured_objs/original-3.obj", {-0.8, 0.5, -0.05}, {0.01, 0.06, 0.01});
  WriteBox(dir + "/textured_objs/original-4.obj", {0, 0.1, -0.01}, {0.3, 0.05, 0.01});
  WriteFile(dir + "/mobility.urdf", R"(<?xml version="1.0"?>
<robot name="partnet_1234">
  <link name="base"/>
  <link name="link_0">
    <visual name="door-1"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-2.obj"/></geometry></visual>
    <visual name="handle-3"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-3.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-2.obj"/></geometry></collision>
  </link>
  <link name="link_1">
    <visual name="drawer-1"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-4.obj"/></geometry></visual>
  </link>
  <link name="link_2">
    <visual name="frame-1"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-1.obj"/></geometry></visual>
  </link>
  <joint name="joint_0" type="revolute">
    <origin xyz="0.45 0 -0.01"/>
    <axis xyz="0 1 0"/>
    <child link="link_0"/>
    <parent link="link_2"/>
    <limit lower="-1.57" upper="0"/>
  </joint>
  <joint name="joint_1" type="prismatic">
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <child link="link_1"/>
    <parent link="link_2"/>
    <limit lower="0" upper="0.4"/>
  </joint>
  <joint name="joint_2" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="link_2"/>
    <parent link="base"/>
  </joint>
</robot>
)");
  WriteFile(dir + "/semantics.txt", "link_0 hinge rotation_door\nlink_1 slider drawer\nlink_2 static cabinet_frame\n");
  return dir;
}

TEST(LoaderTest, PartNetStyleObjectNormalisesJointsFramesAndHandle) {
  const std::string dir = MakePartNetStyleObject(FreshDir("partnet_style"));
  absl::StatusOr<ObjectLoadResult> r = LoadPartNetObject(dir);  // scale 0.7
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->objects.size(), 2u);
  const TaskObject* door = nullptr;
  const TaskObject* drawer = nullptr;
  for (const TaskObject& t : r->objects) (t.joint_kind == JointKind::kRevolute ? door : drawer) = &t;
  ASSERT_TRUE(door && drawer);
  EXPECT_EQ(door->target_link, "link_0");
  EXPECT_EQ(door->id, "1234_link_0");
  // Closed at the upper limit 0: the axis is flipped so that q grows as it opens.
  EXPECT_NEAR(door->q_open_limit, 1.57, 1e-12);
  EXPECT_TRUE(door->joint_axis.isApprox(Eigen::Vector3d(0, -1, 0)));
  EXPECT_EQ(door->open_dir, -1.0);
  // Joint at raw (0.45, 0, -0.01) * 0.7 -> object (0.007, -0.315, 0).
  EXPECT_TRUE(door->joint_in_object.translation().isApprox(Eigen::Vector3d(0.007, -0.315, 0), 1e-9))
      << door->joint_in_object.translation().transpose();
  // Handle: centre of the handle visual, link frame, scaled.
  EXPECT_TRUE(door->has_handle);
  EXPECT_TRUE(door->handle_in_part.isApprox(0.7 * Eigen::Vector3d(-0.8, 0.5, -0.05), 1e-9));
  // Opening with normalised q is the raw joint at -q: the free edge comes out to +x.
  const Eigen::Vector3d free_edge = door->PartInObject(0.5) * Eigen::Vector3d(-0.63, 0.35, 0);
  EXPECT_GT(free_edge.x(), 0.2);
  // Scaled geometry: body is 1 m x 0.7 tall, standing on z = 0, front at x = 0.
  EXPECT_NEAR(door->bounds_min_in_object.z(), 0.0, 1e-9);
  EXPECT_NEAR(door->bounds_max_in_object.z(), 0.7, 1e-9);
  EXPECT_NEAR(door->bounds_min_in_object.x(), -0.42, 1e-9);
  EXPECT_TRUE(door->target.boxes.empty());  // real objects carry meshes only
  EXPECT_EQ(door->target.meshes.size(), 2u);
  // The drawer is body geometry of the door task and vice versa.
  EXPECT_EQ(door->body.meshes.size(), 2u);
  // Drawer: raw axis -z = object +x; limits scaled by 0.7.
  EXPECT_NEAR(drawer->q_open_limit, 0.28, 1e-12);
  EXPECT_EQ(drawer->open_dir, 1.0);
  EXPECT_FALSE(drawer->has_handle);
  const Eigen::Vector3d moved = drawer->PartInObject(0.2).translation() - drawer->PartInObject(0).translation();
  EXPECT_TRUE(moved.isApprox(Eigen::Vector3d(0.2, 0, 0), 1e-9)) << moved.transpose();
  // Scale is a parameter.
  LoaderOptions unit;
  unit.scale = 1.0;
  auto r1 = LoadPartNetObject(dir, unit);
  ASSERT_TRUE(r1.ok());
  EXPECT_NEAR(r1->objects[0].bounds_max_in_object.z(), 1.0, 1e-9);
  EXPECT_EQ(door->content_hash.size(), 64u);
}

// Generates three objects into a PartNet-style directory with a split list.
std::string MakeGeneratedDirectory(const std::string& root, std::vector<std::string>* ids) {
  const Subcategory subs[] = {Subcategory::kOneDoorLeft, Subcategory::kDrawerNoDoor, Subcategory::kTwoDoorRight,
                              Subcategory::kDrawerWithDoor, Subcategory::kOneDoorRight, Subcategory::kTwoDoorLeft,
                              Subcategory::kOneDoorLeft};
  nlohmann::json train = nlohmann::json::array();
  int i = 0;
  for (Subcategory s : subs) {
    const std::string id = "obj" + std::to_string(i);
    auto g = GenerateCabinet(s, 100 + i, id);
    EXPECT_TRUE(g.ok());
    EXPECT_TRUE(WriteGeneratedObject(*g, root + "/" + id).ok());
    ids->push_back(id);
    train.push_back(id);
    ++i;
  }
  WriteFile(root + "/splits.json", nlohmann::json{{"train", train},
                                                  {"test", nlohmann::json::array()},
                                                  {"subcategories", {{"obj6", "two_door_right"}}}}
                                       .dump());
  return root;
}

std::string ReasonFor(const Catalogue& c, const std::string& id) {
  std::string all;
  for (const ObjectProblem& p : c.problems) {
    if (fs::path(p.object_dir).filename() == id) all += p.reason + "\n";
  }
  return all;
}

std::string Replace(std::string s, const std::string& pattern, const std::string& with) {
  return std::regex_replace(s, std::regex(pattern), with, std::regex_constants::format_first_only);
}

TEST(LoaderTest, BrokenCopiesAreReportedWithReasonAndTheRestLoads) {
  std::vector<std::string> ids;
  const std::string root = MakeGeneratedDirectory(FreshDir("broken"), &ids);
  // obj0: missing mesh file.
  fs::remove(root + "/obj0/textured_objs/link_1-door_panel.obj");
  // obj1: bad joint limit (upper < lower) on the first drawer.
  {
    auto u = ReadFileToString(root + "/obj1/mobility.urdf");
    WriteFile(root + "/obj1/mobility.urdf", Replace(*u, "lower=\"0\" upper=\"[0-9.e-]+\"", "lower=\"0.5\" upper=\"0.1\""));
  }
  // obj2: unknown joint type.
  {
    auto u = ReadFileToString(root + "/obj2/mobility.urdf");
    WriteFile(root + "/obj2/mobility.urdf", Replace(*u, "type=\"revolute\"", "type=\"banana\""));
  }
  // obj3: empty mesh.
  WriteFile(root + "/obj3/textured_objs/link_0-top.obj", "# nothing here\n");
  // obj4: malformed XML.
  {
    auto u = ReadFileToString(root + "/obj4/mobility.urdf");
    WriteFile(root + "/obj4/mobility.urdf", u->substr(0, u->size() / 2));
  }
  // obj5: malformed attribute (non-numeric limit).
  {
    auto u = ReadFileToString(root + "/obj5/mobility.urdf");
    WriteFile(root + "/obj5/mobility.urdf", Replace(*u, "upper=\"1.57\"", "upper=\"wide\""));
  }
  // obj6 stays intact.
  absl::StatusOr<Catalogue> c = LoadCatalogue(root);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_NE(ReasonFor(*c, "obj0").find("missing mesh file 'textured_objs/link_1-door_panel.obj'"), std::string::npos)
      << ReasonFor(*c, "obj0");
  EXPECT_NE(ReasonFor(*c, "obj1").find("bad limit: lower=0.5 upper=0.1"), std::string::npos) << ReasonFor(*c, "obj1");
  EXPECT_NE(ReasonFor(*c, "obj2").find("banana"), std::string::npos) << ReasonFor(*c, "obj2");
  EXPECT_NE(ReasonFor(*c, "obj3").find("link_0-top.obj"), std::string::npos) << ReasonFor(*c, "obj3");
  EXPECT_NE(ReasonFor(*c, "obj4").find("rejected by the URDF parser"), std::string::npos) << ReasonFor(*c, "obj4");
  EXPECT_NE(ReasonFor(*c, "obj5").find("rejected by the URDF parser"), std::string::npos) << ReasonFor(*c, "obj5");
  // obj1 has other drawers? Its usable ones still load; obj6 loads completely.
  std::set<std::string> loaded;
  for (const CatalogueObject& o : c->objects) loaded.insert(o.object.object_name);
  EXPECT_TRUE(loaded.count("obj6"));
  for (const CatalogueObject& o : c->objects) {
    // splits.json's label overrides the object's own (one_door_left).
    if (o.object.object_name == "obj6") {
      EXPECT_EQ(o.object.subcategory, Subcategory::kTwoDoorRight);
    }
  }
  for (const char* bad : {"obj0", "obj2", "obj3", "obj4", "obj5"}) EXPECT_FALSE(loaded.count(bad)) << bad;
  // The directory loader reports the same way.
  auto d = LoadPartNetDirectory(root);
  ASSERT_TRUE(d.ok());
  EXPECT_GE(d->problems.size(), 6u);
  bool obj6 = false;
  for (const TaskObject& t : d->objects) obj6 |= t.object_name == "obj6";
  EXPECT_TRUE(obj6);
}

TEST(LoaderTest, UnsupportedTargetJointTypeAndMissingGeometryAreNamed) {
  std::vector<std::string> ids;
  const std::string root = MakeGeneratedDirectory(FreshDir("unsupported"), &ids);
  // A door semantic on a prismatic joint; a drawer link without geometry.
  {
    auto u = ReadFileToString(root + "/obj0/mobility.urdf");
    WriteFile(root + "/obj0/mobility.urdf", Replace(*u, "type=\"revolute\"", "type=\"floating\""));
  }
  auto r = LoadPartNetObject(root + "/obj0");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("floating"), std::string::npos) << r.status();
  EXPECT_NE(r.status().message().find("unsupported joint type"), std::string::npos) << r.status();
  {
    auto u = ReadFileToString(root + "/obj1/mobility.urdf");
    // Drop every visual and collision of link_1.
    std::string s = *u;
    const size_t a = s.find("<link name=\"link_1\">");
    const size_t b = s.find("</link>", a);
    s = s.substr(0, a) + "<link name=\"link_1\">\n  " + s.substr(b);
    WriteFile(root + "/obj1/mobility.urdf", s);
  }
  auto r1 = LoadPartNetObject(root + "/obj1");
  const std::string msg = r1.ok() ? (r1->problems.empty() ? "" : r1->problems[0]) : std::string(r1.status().message());
  EXPECT_NE(msg.find("link 'link_1': target link has no geometry"), std::string::npos) << msg;
  EXPECT_FALSE(LoadPartNetObject(root + "/does_not_exist").ok());
}

}  // namespace
}  // namespace e2eaff::assets
