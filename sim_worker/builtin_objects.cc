#include "sim_worker/builtin_objects.h"

#include <algorithm>
#include <string>

#include "absl/strings/str_cat.h"
#include "assets/cabinet_generator.h"
#include "assets/partnet_loader.h"

namespace e2eaff::sim {
namespace {

using Eigen::Vector3d;
using assets::CollisionBox;
using assets::PartGeometry;

CollisionBox Box(const Vector3d& lo, const Vector3d& hi) {
  CollisionBox b;
  b.box_in_frame = Eigen::Isometry3d::Identity();
  b.box_in_frame.translation() = 0.5 * (lo + hi);
  b.half_extents_m = 0.5 * (hi - lo);
  return b;
}

void AddBoxMesh(const CollisionBox& b, const std::string& name, PartGeometry* g) {
  assets::PartMesh m;
  m.name = name;
  for (int c = 0; c < 8; ++c) {
    const Vector3d s((c & 1) ? 1 : -1, (c & 2) ? 1 : -1, (c & 4) ? 1 : -1);
    m.vertices.push_back(b.box_in_frame * Vector3d(s.cwiseProduct(b.half_extents_m)));
  }
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) m.triangles.emplace_back(t[0], t[1], t[2]);
  g->meshes.push_back(m);
}

void Add(PartGeometry* g, const CollisionBox& b, const std::string& name, bool meshes) {
  g->boxes.push_back(b);
  if (meshes) AddBoxMesh(b, name, g);
}

// Vertical bar handle on two posts, standing on the face x = x0, centred at
// (y, z); returns the bar centre.
Vector3d VerticalHandle(PartGeometry* g, double x0, double y, double z, bool meshes) {
  Add(g, Box({x0, y - 0.01, z + 0.05}, {x0 + 0.04, y + 0.01, z + 0.07}), "handle_post_0", meshes);
  Add(g, Box({x0, y - 0.01, z - 0.07}, {x0 + 0.04, y + 0.01, z - 0.05}), "handle_post_1", meshes);
  Add(g, Box({x0 + 0.04, y - 0.01, z - 0.09}, {x0 + 0.06, y + 0.01, z + 0.09}), "handle_bar", meshes);
  return {x0 + 0.05, y, z};
}

Vector3d HorizontalHandle(PartGeometry* g, double x0, double y, double z, bool meshes) {
  Add(g, Box({x0, y + 0.05, z - 0.01}, {x0 + 0.04, y + 0.07, z + 0.01}), "handle_post_0", meshes);
  Add(g, Box({x0, y - 0.07, z - 0.01}, {x0 + 0.04, y - 0.05, z + 0.01}), "handle_post_1", meshes);
  Add(g, Box({x0 + 0.04, y - 0.09, z - 0.01}, {x0 + 0.06, y + 0.09, z + 0.01}), "handle_bar", meshes);
  return {x0 + 0.05, y, z};
}

}  // namespace

std::shared_ptr<assets::TaskObject> MakeBuiltinCabinet(assets::Subcategory sub,
                                                       const BuiltinCabinetOptions& o) {
  using assets::Subcategory;
  auto obj = std::make_shared<assets::TaskObject>();
  const double W = o.width_m, H = o.height_m, D = o.depth_m, p = o.panel_m;
  const bool mm = o.with_meshes;
  PartGeometry& body = obj->body;
  // Carcass, open at the front (x = 0).
  Add(&body, Box({-D, -W / 2, 0}, {-D + p, W / 2, H}), "back", mm);
  Add(&body, Box({-D, -W / 2, 0}, {0, -W / 2 + p, H}), "side_l", mm);
  Add(&body, Box({-D, W / 2 - p, 0}, {0, W / 2, H}), "side_r", mm);
  Add(&body, Box({-D, -W / 2, 0}, {0, W / 2, p}), "bottom", mm);
  Add(&body, Box({-D, -W / 2, H - p}, {0, W / 2, H}), "top", mm);

  const bool door = sub == Subcategory::kOneDoorLeft || sub == Subcategory::kOneDoorRight ||
                    sub == Subcategory::kTwoDoorLeft || sub == Subcategory::kTwoDoorRight;
  obj->subcategory = sub;
  obj->target_link = door ? "door" : "drawer";
  obj->object_name = std::string("builtin_") + std::to_string(static_cast<int>(sub));
  obj->id = obj->object_name + "_" + obj->target_link;
  obj->has_handle = true;
  if (door) {
    obj->joint_kind = assets::JointKind::kRevolute;
    obj->q_open_limit = o.door_open_limit_rad;
    const bool two = sub == Subcategory::kTwoDoorLeft || sub == Subcategory::kTwoDoorRight;
    const bool left = sub == Subcategory::kOneDoorLeft || sub == Subcategory::kTwoDoorLeft;
    const double dw = two ? W / 2 : W;  // door width
    // Hinge on the robot's left (−y) or right (+y) edge; door extends inwards.
    const double hinge_y = left ? -W / 2 : W / 2;
    const double s = left ? 1.0 : -1.0;  // door extends along s·y in its frame
    obj->joint_in_object = Eigen::Isometry3d::Identity();
    obj->joint_in_object.translation() = Vector3d(0, hinge_y, 0);
    obj->joint_axis = Vector3d(0, 0, left ? -1.0 : 1.0);  // outward opening
    obj->open_dir = obj->joint_axis.z() > 0 ? 1.0 : -1.0;
    const double y0 = std::min(0.0, s * dw), y1 = std::max(0.0, s * dw);
    Add(&obj->target, Box({0, y0, 0}, {p, y1, H}), "door_panel", mm);
    obj->handle_in_part = VerticalHandle(&obj->target, p, s * (dw - 0.06), H / 2, mm);
    if (two) {  // the other door, rigid
      const double oy0 = left ? 0.0 : -W / 2, oy1 = left ? W / 2 : 0.0;
      Add(&body, Box({0, oy0, 0}, {p, oy1, H}), "other_door", mm);
      VerticalHandle(&body, p, left ? 0.06 : -0.06, H / 2, mm);
    }
  } else {
    obj->joint_kind = assets::JointKind::kPrismatic;
    obj->q_open_limit = o.drawer_open_limit_m;
    const double dh = 0.2;            // drawer front height
    const double zd = H - dh;         // drawer bottom edge
    obj->joint_in_object = Eigen::Isometry3d::Identity();
    obj->joint_in_object.translation() = Vector3d(0, 0, zd);
    obj->joint_axis = Vector3d::UnitX();
    obj->open_dir = 1.0;
    PartGeometry& t = obj->target;
    Add(&t, Box({0, -W / 2, 0}, {p, W / 2, dh}), "drawer_front", mm);
    const double iw = W / 2 - p - 0.005, back = -D + 2 * p + 0.01;
    Add(&t, Box({back, -iw, 0.005}, {0, iw, 0.005 + p}), "drawer_bottom", mm);
    Add(&t, Box({back, -iw, 0.005}, {0, -iw + p, dh - 0.03}), "drawer_side_l", mm);
    Add(&t, Box({back, iw - p, 0.005}, {0, iw, dh - 0.03}), "drawer_side_r", mm);
    Add(&t, Box({back, -iw, 0.005}, {back + p, iw, dh - 0.03}), "drawer_back", mm);
    obj->handle_in_part = HorizontalHandle(&t, p, 0.0, dh / 2, mm);
    if (sub == Subcategory::kDrawerWithDoor) {
      Add(&body, Box({0, -W / 2, 0}, {p, W / 2, zd - 0.005}), "fixed_door", mm);
      VerticalHandle(&body, p, W / 2 - 0.06, zd / 2, mm);
    } else {
      Add(&body, Box({-p, -W / 2, 0}, {0, W / 2, zd - 0.005}), "front_panel", mm);
    }
  }
  // Bounds over body and closed target.
  Eigen::Vector3d lo = Vector3d::Constant(1e9), hi = Vector3d::Constant(-1e9);
  auto extend = [&](const CollisionBox& b, const Eigen::Isometry3d& frame) {
    for (int c = 0; c < 8; ++c) {
      const Vector3d s((c & 1) ? 1 : -1, (c & 2) ? 1 : -1, (c & 4) ? 1 : -1);
      const Vector3d v = frame * (b.box_in_frame * Vector3d(s.cwiseProduct(b.half_extents_m)));
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  };
  for (const auto& b : body.boxes) extend(b, Eigen::Isometry3d::Identity());
  for (const auto& b : obj->target.boxes) extend(b, obj->joint_in_object);
  obj->bounds_min_in_object = lo;
  obj->bounds_max_in_object = hi;
  return obj;
}

absl::StatusOr<std::shared_ptr<const assets::TaskObject>> MakeGeneratedBarCabinet(
    assets::Subcategory subcategory, uint64_t seed, const std::string& root_dir) {
  assets::GeneratorConfig gc;
  const double vertical_bar[4] = {1, 0, 0, 0}, horizontal_bar[4] = {0, 1, 0, 0};
  std::copy(vertical_bar, vertical_bar + 4, gc.door_handle_weights);
  std::copy(horizontal_bar, horizontal_bar + 4, gc.drawer_handle_weights);
  const std::string name = absl::StrCat("gen_", static_cast<int>(subcategory), "_", seed);
  auto gen = assets::GenerateCabinet(subcategory, seed, name, gc);
  if (!gen.ok()) return gen.status();
  const std::string dir = root_dir + "/" + name;
  if (auto st = assets::WriteGeneratedObject(*gen, dir); !st.ok()) return st;
  assets::LoaderOptions lo;
  lo.only_link = gen->target_link;
  auto loaded = assets::LoadPartNetObject(dir, lo);
  if (!loaded.ok()) return loaded.status();
  if (loaded->objects.empty()) return absl::NotFoundError(absl::StrCat(dir, ": no task object in the generated cabinet"));
  return std::make_shared<const assets::TaskObject>(loaded->objects.front());
}

}  // namespace e2eaff::sim
