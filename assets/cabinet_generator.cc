#include "assets/cabinet_generator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "assets/content_hash.h"
#include "assets/subcategory.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"

namespace e2eaff::assets {
namespace {

using Eigen::Vector3d;

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed ^ 0x9E3779B97F4A7C15ULL) {}
  double Unit() { return static_cast<double>(gen_() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Unit(); }
  int Int(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(std::min<uint64_t>(gen_() % static_cast<uint64_t>(hi - lo + 1),
                                                    static_cast<uint64_t>(hi - lo)));
  }
  bool Bernoulli(double p) { return Unit() < p; }
  int Weighted(const double w[4]) {
    double total = w[0] + w[1] + w[2] + w[3];
    double u = Unit() * total;
    for (int i = 0; i < 4; ++i) {
      if (u < w[i]) return i;
      u -= w[i];
    }
    return 3;
  }

 private:
  std::mt19937_64 gen_;
};

// Box from min/max corners in the object frame.
GenBox BoxMinMax(const std::string& name, const Vector3d& lo, const Vector3d& hi,
                 bool handle = false) {
  GenBox b;
  b.name = name;
  b.center_in_object = 0.5 * (lo + hi);
  b.half_extents_m = 0.5 * (hi - lo);
  b.is_handle = handle;
  return b;
}

// Front geometry of a moving panel whose front face is at x = 0.
struct FrontRect {
  double y0, y1, z0, z1;  // extent on the front face
};

// Adds a handle on the front face (x = front_x) of a part. (cy, cz) is the
// centre of the grip on the face. Returns the handle kind actually built.
void AddHandle(HandleKind kind, double front_x, double cy, double cz, Rng& rng,
               const GeneratorConfig& c, double max_len, GenPart* part,
               nlohmann::json* params) {
  part->handle = kind;
  if (kind == HandleKind::kNone) return;
  if (kind == HandleKind::kKnob) {
    const double neck = rng.Uniform(c.knob_neck_min_m, c.knob_neck_max_m);
    const double neck_len = rng.Uniform(c.knob_neck_length_min_m, c.knob_neck_length_max_m);
    const double head = rng.Uniform(c.knob_head_min_m, c.knob_head_max_m);
    const double head_t = rng.Uniform(c.knob_head_thickness_min_m, c.knob_head_thickness_max_m);
    part->boxes.push_back(BoxMinMax("knob_neck", {front_x, cy - neck / 2, cz - neck / 2},
                                    {front_x + neck_len, cy + neck / 2, cz + neck / 2}));
    part->boxes.push_back(BoxMinMax("handle_knob",
                                    {front_x + neck_len, cy - head / 2, cz - head / 2},
                                    {front_x + neck_len + head_t, cy + head / 2, cz + head / 2},
                                    true));
    (*params)["handle"] = {{"kind", "knob"},      {"neck_m", neck},       {"neck_length_m", neck_len},
                           {"head_m", head},      {"head_thickness_m", head_t},
                           {"center_y_m", cy},    {"center_z_m", cz}};
    return;
  }
  const double bar = rng.Uniform(c.bar_thickness_min_m, c.bar_thickness_max_m);
  double len = rng.Uniform(c.bar_length_min_m, c.bar_length_max_m);
  len = std::min(len, max_len);
  const double gap = rng.Uniform(c.bar_gap_min_m, c.bar_gap_max_m);
  const double post = std::max(0.010, 0.8 * bar);
  const bool vertical = kind == HandleKind::kVerticalBar;
  // Axis along the bar: z (vertical) or y (horizontal).
  auto span = [&](double along_lo, double along_hi, double x0, double x1, double thick) {
    Vector3d lo, hi;
    lo.x() = x0;
    hi.x() = x1;
    if (vertical) {
      lo.y() = cy - thick / 2; hi.y() = cy + thick / 2;
      lo.z() = cz + along_lo;  hi.z() = cz + along_hi;
    } else {
      lo.z() = cz - thick / 2; hi.z() = cz + thick / 2;
      lo.y() = cy + along_lo;  hi.y() = cy + along_hi;
    }
    return std::make_pair(lo, hi);
  };
  auto p0 = span(-len / 2, -len / 2 + post, front_x, front_x + gap, post);
  auto p1 = span(len / 2 - post, len / 2, front_x, front_x + gap, post);
  auto b = span(-len / 2, len / 2, front_x + gap, front_x + gap + bar, bar);
  part->boxes.push_back(BoxMinMax("standoff_0", p0.first, p0.second));
  part->boxes.push_back(BoxMinMax("standoff_1", p1.first, p1.second));
  part->boxes.push_back(BoxMinMax("handle_bar", b.first, b.second, true));
  (*params)["handle"] = {{"kind", HandleKindName(kind)}, {"bar_thickness_m", bar},
                         {"bar_length_m", len},          {"gap_m", gap},
                         {"post_m", post},               {"center_y_m", cy},
                         {"center_z_m", cz}};
}

// The carcass: sides, top, bottom, back, plinth. Interior returned.
struct Carcass {
  double W, H, D, t, tb, plinth;
  double y_in0, y_in1, z_in0, z_in1, x_back_in;  // interior box (x up to 0)
};

Carcass MakeCarcass(Rng& rng, const GeneratorConfig& c, double width_min, GenPart* frame,
                    nlohmann::json* params) {
  Carcass k;
  k.W = rng.Uniform(std::max(width_min, c.width_min_m), c.width_max_m);
  k.H = rng.Uniform(c.height_min_m, c.height_max_m);
  k.D = rng.Uniform(c.depth_min_m, c.depth_max_m);
  k.t = rng.Uniform(c.panel_thickness_min_m, c.panel_thickness_max_m);
  k.tb = std::max(0.006, 0.5 * k.t);
  k.plinth = rng.Bernoulli(0.5) ? rng.Uniform(0.0, c.plinth_max_m) : 0.0;
  const double W2 = k.W / 2;
  k.y_in0 = -W2 + k.t;
  k.y_in1 = W2 - k.t;
  k.z_in0 = k.plinth + k.t;
  k.z_in1 = k.H - k.t;
  k.x_back_in = -k.D + k.tb;
  frame->boxes.push_back(BoxMinMax("side_left", {-k.D, -W2, 0}, {0, -W2 + k.t, k.H}));
  frame->boxes.push_back(BoxMinMax("side_right", {-k.D, W2 - k.t, 0}, {0, W2, k.H}));
  frame->boxes.push_back(BoxMinMax("top", {-k.D, k.y_in0, k.H - k.t}, {0, k.y_in1, k.H}));
  frame->boxes.push_back(
      BoxMinMax("bottom", {k.x_back_in, k.y_in0, k.plinth}, {0, k.y_in1, k.plinth + k.t}));
  frame->boxes.push_back(
      BoxMinMax("back", {-k.D, k.y_in0, k.plinth}, {k.x_back_in, k.y_in1, k.H - k.t}));
  if (k.plinth > 0.01) {
    frame->boxes.push_back(
        BoxMinMax("plinth", {k.x_back_in, k.y_in0, 0}, {-0.02, k.y_in1, k.plinth}));
  }
  (*params)["outer_m"] = {{"depth", k.D}, {"width", k.W}, {"height", k.H}};
  (*params)["panel_thickness_m"] = k.t;
  (*params)["back_thickness_m"] = k.tb;
  (*params)["plinth_m"] = k.plinth;
  return k;
}

HandleKind DrawHandle(Rng& rng, const double w[4]) { return static_cast<HandleKind>(rng.Weighted(w)); }

// A door in the opening [y0,y1] x [z0,z1] (front face at x=0), hinged at the
// left (-y) or right (+y) edge.
GenPart MakeDoor(const std::string& link, double y0, double y1, double z0, double z1, bool hinge_left,
                 Rng& rng, const GeneratorConfig& c, nlohmann::json* params) {
  GenPart d;
  d.link = link;
  d.is_static = false;
  d.joint_kind = JointKind::kRevolute;
  d.semantic = "rotation_door";
  const double td = rng.Uniform(c.front_thickness_min_m, c.front_thickness_max_m);
  d.boxes.push_back(BoxMinMax("door_panel", {-td, y0, z0}, {0, y1, z1}));
  // Hinge line: the front, hinge-side edge; q > 0 swings the free edge to +x.
  d.joint_origin_in_object = Vector3d(0, hinge_left ? y0 : y1, 0.5 * (z0 + z1));
  d.axis_in_object = hinge_left ? Vector3d(0, 0, -1) : Vector3d(0, 0, 1);
  d.upper_limit = c.door_open_limit_rad;
  HandleKind kind = DrawHandle(rng, c.door_handle_weights);
  const double width = y1 - y0;
  const double inset = rng.Uniform(0.035, 0.07);
  const double door_h = z1 - z0;
  const double margin = std::min(0.1, 0.5 * door_h);
  double cz = z0 + rng.Uniform(0.4, 0.7) * door_h;
  cz = std::min(cz, c.max_handle_height_m);
  cz = std::clamp(cz, z0 + margin, z1 - margin);
  double cy;
  double max_len = 0.16;
  if (kind == HandleKind::kHorizontalBar) {
    max_len = std::max(0.06, width - inset - 0.03);
    const double len_guess = std::min(max_len, 0.5 * (c.bar_length_min_m + c.bar_length_max_m));
    cy = hinge_left ? y1 - inset - len_guess / 2 : y0 + inset + len_guess / 2;
    // the bar length is drawn in AddHandle; keep it within the door
    max_len = std::min(max_len, 2 * (hinge_left ? (y1 - 0.01 - cy) : (cy - y0 - 0.01)));
    max_len = std::min(max_len, 2 * (hinge_left ? (cy - y0 - 0.01) : (y1 - 0.01 - cy)));
  } else {
    cy = hinge_left ? y1 - inset : y0 + inset;
    max_len = std::min(max_len, (z1 - z0) - 0.04);
    // keep the bar inside the panel vertically
    max_len = std::min(max_len, 2 * std::min(cz - z0 - 0.01, z1 - 0.01 - cz));
  }
  // A bar that does not fit becomes a knob.
  if (kind != HandleKind::kKnob && kind != HandleKind::kNone && max_len < 0.75 * c.bar_length_min_m) {
    kind = HandleKind::kKnob;
    cy = hinge_left ? y1 - inset : y0 + inset;
  }
  nlohmann::json p;
  p["link"] = link;
  p["hinge"] = hinge_left ? "left" : "right";
  p["thickness_m"] = td;
  p["opening_m"] = {{"y0", y0}, {"y1", y1}, {"z0", z0}, {"z1", z1}};
  AddHandle(kind, 0.0, cy, cz, rng, c, max_len, &d, &p);
  if (kind == HandleKind::kNone) p["handle"] = {{"kind", "none"}};
  (*params)["parts"].push_back(p);
  return d;
}

// A drawer in the opening [y0,y1] x [z0,z1] of interior depth to x_back.
GenPart MakeDrawer(const std::string& link, double y0, double y1, double z0, double z1,
                   double x_back, Rng& rng, const GeneratorConfig& c, nlohmann::json* params) {
  GenPart d;
  d.link = link;
  d.is_static = false;
  d.joint_kind = JointKind::kPrismatic;
  d.semantic = "drawer";
  const double tf = rng.Uniform(c.front_thickness_min_m, c.front_thickness_max_m);
  const double g = c.part_gap_m;
  const double ts = 0.010;  // drawer box board thickness
  const double box_depth = (-tf - g) - x_back;
  const double box_h = std::max(0.04, rng.Uniform(0.55, 0.8) * (z1 - z0));
  const double xb0 = -tf - box_depth;
  d.boxes.push_back(BoxMinMax("drawer_front", {-tf, y0, z0}, {0, y1, z1}));
  d.boxes.push_back(BoxMinMax("drawer_bottom", {xb0, y0 + g, z0 + g}, {-tf, y1 - g, z0 + g + ts}));
  d.boxes.push_back(
      BoxMinMax("drawer_side_left", {xb0, y0 + g, z0 + g + ts}, {-tf, y0 + g + ts, z0 + g + box_h}));
  d.boxes.push_back(
      BoxMinMax("drawer_side_right", {xb0, y1 - g - ts, z0 + g + ts}, {-tf, y1 - g, z0 + g + box_h}));
  d.boxes.push_back(BoxMinMax("drawer_back", {xb0, y0 + g + ts, z0 + g + ts},
                              {xb0 + ts, y1 - g - ts, z0 + g + box_h}));
  d.joint_origin_in_object = Vector3d(0, 0.5 * (y0 + y1), 0.5 * (z0 + z1));
  d.axis_in_object = Vector3d::UnitX();
  d.upper_limit = std::min(rng.Uniform(c.drawer_travel_min_m, c.drawer_travel_max_m), box_depth);
  HandleKind kind = DrawHandle(rng, c.drawer_handle_weights);
  const double front_h = z1 - z0;
  if (kind == HandleKind::kVerticalBar && front_h < c.bar_length_min_m + 0.04) {
    kind = HandleKind::kHorizontalBar;
  }
  const double cy = 0.5 * (y0 + y1) + rng.Uniform(-0.1, 0.1) * (y1 - y0) * 0.5;
  const double cz_offset = rng.Uniform(0.0, 0.2) * front_h;
  const double cz = 0.5 * (z0 + z1) + (kind == HandleKind::kVerticalBar ? 0.0 : cz_offset);
  double max_len = kind == HandleKind::kVerticalBar
                       ? front_h - 0.04
                       : 2 * std::min(cy - y0 - 0.02, y1 - 0.02 - cy);
  if (kind != HandleKind::kKnob && kind != HandleKind::kNone && max_len < 0.75 * c.bar_length_min_m) {
    kind = HandleKind::kKnob;
  }
  nlohmann::json p;
  p["link"] = link;
  p["front_thickness_m"] = tf;
  p["box_depth_m"] = box_depth;
  p["box_height_m"] = box_h;
  p["opening_m"] = {{"y0", y0}, {"y1", y1}, {"z0", z0}, {"z1", z1}};
  AddHandle(kind, 0.0, cy, cz, rng, c, max_len, &d, &p);
  if (kind == HandleKind::kNone) p["handle"] = {{"kind", "none"}};
  (*params)["parts"].push_back(p);
  return d;
}

double GripHeight(const GenPart& p) {
  for (const GenBox& b : p.boxes) {
    if (b.is_handle) return b.center_in_object.z();
  }
  return p.joint_origin_in_object.z();
}

// Splits [z0, z1] into n rows separated by dividers of thickness t; returns
// row extents bottom to top.
std::vector<std::pair<double, double>> SplitRows(double z0, double z1, int n, double t, Rng& rng) {
  std::vector<double> w(n);
  double sum = 0;
  for (double& x : w) sum += (x = rng.Uniform(0.8, 1.2));
  const double avail = (z1 - z0) - (n - 1) * t;
  std::vector<std::pair<double, double>> rows;
  double z = z0;
  for (int i = 0; i < n; ++i) {
    const double h = avail * w[i] / sum;
    rows.push_back({z, z + h});
    z += h + t;
  }
  rows.back().second = z1;
  return rows;
}

void AddShelves(const Carcass& k, double z0, double z1, double x_front, Rng& rng,
                const GeneratorConfig& c, GenPart* frame, const std::string& prefix) {
  const int n = rng.Int(0, c.max_shelves);
  for (int i = 0; i < n; ++i) {
    const double z = z0 + (z1 - z0) * (i + 1) / (n + 1);
    if (z - k.t / 2 < z0 + 0.05 || z + k.t / 2 > z1 - 0.05) continue;
    frame->boxes.push_back(BoxMinMax(absl::StrCat(prefix, "shelf_", i),
                                     {k.x_back_in, k.y_in0, z - k.t / 2},
                                     {x_front, k.y_in1, z + k.t / 2}));
  }
}

}  // namespace

std::string HandleKindName(HandleKind k) {
  switch (k) {
    case HandleKind::kVerticalBar: return "vertical_bar";
    case HandleKind::kHorizontalBar: return "horizontal_bar";
    case HandleKind::kKnob: return "knob";
    case HandleKind::kNone: return "none";
  }
  return "none";
}

absl::StatusOr<GeneratedObject> GenerateCabinet(Subcategory sub, uint64_t seed,
                                                const std::string& name,
                                                const GeneratorConfig& c) {
  if (absl::Status s = c.Validate(); !s.ok()) return s;
  if (sub == Subcategory::kUnknown) {
    return absl::InvalidArgumentError("GenerateCabinet: subcategory 'unknown' cannot be generated");
  }
  GeneratedObject obj;
  obj.name = name;
  obj.subcategory = sub;
  obj.seed = seed;
  Rng rng(seed * 6364136223846793005ULL + static_cast<uint64_t>(sub) + 1);
  nlohmann::json params;
  params["parts"] = nlohmann::json::array();
  GenPart frame;
  frame.link = "link_0";
  frame.semantic = "cabinet_frame";
  const bool two_doors = sub == Subcategory::kTwoDoorLeft || sub == Subcategory::kTwoDoorRight;
  Carcass k = MakeCarcass(rng, c, two_doors ? c.two_door_width_min_m : c.width_min_m, &frame, &params);
  const double g = c.part_gap_m;
  std::vector<GenPart> moving;
  auto next_link = [&]() { return absl::StrCat("link_", 1 + moving.size()); };
  const double x_shelf_front = -c.front_thickness_max_m - g;

  switch (sub) {
    case Subcategory::kOneDoorLeft:
    case Subcategory::kOneDoorRight: {
      const bool left = sub == Subcategory::kOneDoorLeft;
      AddShelves(k, k.z_in0, k.z_in1, x_shelf_front, rng, c, &frame, "");
      moving.push_back(MakeDoor(next_link(), k.y_in0 + g, k.y_in1 - g, k.z_in0 + g, k.z_in1 - g,
                                left, rng, c, &params));
      obj.target_link = moving.back().link;
      break;
    }
    case Subcategory::kTwoDoorLeft:
    case Subcategory::kTwoDoorRight: {
      AddShelves(k, k.z_in0, k.z_in1, x_shelf_front, rng, c, &frame, "");
      const double ym = 0.5 * (k.y_in0 + k.y_in1);
      moving.push_back(MakeDoor(next_link(), k.y_in0 + g, ym - g / 2, k.z_in0 + g, k.z_in1 - g, true,
                                rng, c, &params));
      moving.push_back(MakeDoor(next_link(), ym + g / 2, k.y_in1 - g, k.z_in0 + g, k.z_in1 - g,
                                false, rng, c, &params));
      obj.target_link = sub == Subcategory::kTwoDoorLeft ? "link_1" : "link_2";
      break;
    }
    case Subcategory::kDrawerNoDoor: {
      const int max_n = std::max(
          1, std::min(c.max_drawers,
                      static_cast<int>((k.z_in1 - k.z_in0) / (c.min_drawer_front_height_m + k.t))));
      const int n = rng.Int(1, max_n);
      auto rows = SplitRows(k.z_in0, k.z_in1, n, k.t, rng);
      for (int i = 0; i + 1 < n; ++i) {
        frame.boxes.push_back(BoxMinMax(absl::StrCat("divider_", i),
                                        {k.x_back_in, k.y_in0, rows[i].second},
                                        {0, k.y_in1, rows[i + 1].first}));
      }
      for (int i = 0; i < n; ++i) {
        moving.push_back(MakeDrawer(next_link(), k.y_in0 + g, k.y_in1 - g, rows[i].first + g,
                                    rows[i].second - g, k.x_back_in + g, rng, c, &params));
      }
      break;
    }
    case Subcategory::kDrawerWithDoor: {
      // Drawer section (1-2 rows) above or below a door section.
      const double inner_h = k.z_in1 - k.z_in0;
      int n_drawers = rng.Int(1, 2);
      double row_h = rng.Uniform(0.13, 0.22);
      if (n_drawers * (row_h + k.t) > 0.6 * inner_h) n_drawers = 1;
      row_h = std::min(row_h, 0.45 * inner_h - k.t);
      const double section = n_drawers * row_h + (n_drawers - 1) * k.t;
      bool drawers_on_top = rng.Bernoulli(0.6);
      if (k.z_in1 - row_h / 2 > c.max_handle_height_m) drawers_on_top = false;
      double dz0, dz1, doorz0, doorz1;
      if (drawers_on_top) {
        dz1 = k.z_in1;
        dz0 = dz1 - section;
        doorz0 = k.z_in0;
        doorz1 = dz0 - k.t;
      } else {
        dz0 = k.z_in0;
        dz1 = dz0 + section;
        doorz0 = dz1 + k.t;
        doorz1 = k.z_in1;
      }
      frame.boxes.push_back(BoxMinMax("section_divider",
                                      {k.x_back_in, k.y_in0, drawers_on_top ? doorz1 : dz1},
                                      {0, k.y_in1, drawers_on_top ? dz0 : doorz0}));
      auto rows = SplitRows(dz0, dz1, n_drawers, k.t, rng);
      for (int i = 0; i + 1 < n_drawers; ++i) {
        frame.boxes.push_back(BoxMinMax(absl::StrCat("divider_", i),
                                        {k.x_back_in, k.y_in0, rows[i].second},
                                        {0, k.y_in1, rows[i + 1].first}));
      }
      for (int i = 0; i < n_drawers; ++i) {
        moving.push_back(MakeDrawer(next_link(), k.y_in0 + g, k.y_in1 - g, rows[i].first + g,
                                    rows[i].second - g, k.x_back_in + g, rng, c, &params));
      }
      AddShelves(k, doorz0, doorz1, x_shelf_front, rng, c, &frame, "door_section_");
      const bool two = k.W > c.two_door_width_min_m && rng.Bernoulli(0.5);
      if (two) {
        const double ym = 0.5 * (k.y_in0 + k.y_in1);
        moving.push_back(MakeDoor(next_link(), k.y_in0 + g, ym - g / 2, doorz0 + g, doorz1 - g, true,
                                  rng, c, &params));
        moving.push_back(MakeDoor(next_link(), ym + g / 2, k.y_in1 - g, doorz0 + g, doorz1 - g,
                                  false, rng, c, &params));
      } else {
        moving.push_back(MakeDoor(next_link(), k.y_in0 + g, k.y_in1 - g, doorz0 + g, doorz1 - g,
                                  rng.Bernoulli(0.5), rng, c, &params));
      }
      params["drawers_on_top"] = drawers_on_top;
      break;
    }
    case Subcategory::kUnknown:
      break;
  }
  if (obj.target_link.empty()) {
    // Drawer subcategories: a random drawer whose grip is within reach.
    std::vector<int> candidates;
    for (size_t i = 0; i < moving.size(); ++i) {
      if (moving[i].joint_kind == JointKind::kPrismatic &&
          GripHeight(moving[i]) <= c.max_handle_height_m + 1e-9) {
        candidates.push_back(static_cast<int>(i));
      }
    }
    if (candidates.empty()) {
      for (size_t i = 0; i < moving.size(); ++i) {
        if (moving[i].joint_kind == JointKind::kPrismatic) candidates.push_back(static_cast<int>(i));
      }
    }
    obj.target_link = moving[candidates[rng.Int(0, static_cast<int>(candidates.size()) - 1)]].link;
  }
  obj.parts.push_back(std::move(frame));
  for (GenPart& p : moving) obj.parts.push_back(std::move(p));
  params["target_link"] = obj.target_link;
  obj.parameters = std::move(params);
  return obj;
}

double MaxInterPartPenetration(const GeneratedObject& object, std::string* worst_pair) {
  double worst = 0.0;
  for (size_t a = 0; a < object.parts.size(); ++a) {
    for (size_t b = a + 1; b < object.parts.size(); ++b) {
      for (const GenBox& x : object.parts[a].boxes) {
        for (const GenBox& y : object.parts[b].boxes) {
          const Vector3d d = (x.center_in_object - y.center_in_object).cwiseAbs();
          const Vector3d overlap = (x.half_extents_m + y.half_extents_m) - d;
          const double pen = overlap.minCoeff();  // > 0 iff interiors intersect
          if (pen > worst) {
            worst = pen;
            if (worst_pair) {
              *worst_pair = absl::StrCat(object.parts[a].link, "/", x.name, " vs ",
                                         object.parts[b].link, "/", y.name);
            }
          }
        }
      }
    }
  }
  return worst;
}

// ---------------------------------------------------------------- writing --

namespace {

// Object frame from PartNet raw frame: raw x = -y_obj, raw y = z_obj,
// raw z = -x_obj. kRawToObject * raw = object.
Eigen::Matrix3d RawToObject() {
  Eigen::Matrix3d r;
  r.col(0) = Vector3d(0, -1, 0);
  r.col(1) = Vector3d(0, 0, 1);
  r.col(2) = Vector3d(-1, 0, 0);
  return r;
}

std::string Fmt(double v) {
  if (std::abs(v) < 5e-10) v = 0.0;  // no "-0"
  return absl::StrFormat("%.9g", v);
}
std::string Vec(const Vector3d& v) { return absl::StrCat(Fmt(v.x()), " ", Fmt(v.y()), " ", Fmt(v.z())); }

}  // namespace

absl::Status WriteGeneratedObject(const GeneratedObject& obj, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir + "/textured_objs", ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create directory '", dir, "/textured_objs': ", ec.message()));
  const Eigen::Matrix3d R = RawToObject();
  const Eigen::Matrix3d Rt = R.transpose();
  std::string urdf = absl::StrCat("<?xml version=\"1.0\"?>\n<robot name=\"", obj.name, "\">\n",
                                  "  <link name=\"base\"/>\n");
  std::string joints;
  std::string semantics;
  for (const GenPart& part : obj.parts) {
    // Link frame origin in the object frame: the joint origin (moving parts)
    // or the object origin (the frame); orientation: raw.
    const Vector3d origin = part.is_static ? Vector3d::Zero() : part.joint_origin_in_object;
    std::string visuals, collisions;
    for (const GenBox& b : part.boxes) {
      const Vector3d c_raw = Rt * (b.center_in_object - origin);
      const Vector3d h_raw = (Rt * b.half_extents_m).cwiseAbs();
      const std::string file = absl::StrCat("textured_objs/", part.link, "-", b.name, ".obj");
      Eigen::Isometry3d box_pose = Eigen::Isometry3d::Identity();
      box_pose.translation() = c_raw;
      geometry::TriangleMesh mesh = geometry::MakeBoxMesh(h_raw, box_pose);
      // Round vertex coordinates so the OBJ text is stable.
      if (absl::Status s = geometry::WriteObjFile(dir + "/" + file, mesh, b.name); !s.ok()) return s;
      absl::StrAppend(&visuals, "    <visual name=\"", b.name, "\">\n      <origin xyz=\"0 0 0\"/>\n",
                      "      <geometry><mesh filename=\"", file, "\"/></geometry>\n    </visual>\n");
      absl::StrAppend(&collisions, "    <collision name=\"", b.name, "\">\n      <origin xyz=\"",
                      Vec(c_raw), "\" rpy=\"0 0 0\"/>\n      <geometry><box size=\"",
                      Vec(2 * h_raw), "\"/></geometry>\n    </collision>\n");
    }
    absl::StrAppend(&urdf, "  <link name=\"", part.link, "\">\n", visuals, collisions, "  </link>\n");
    if (part.is_static) {
      absl::StrAppend(&joints, "  <joint name=\"joint_", part.link.substr(5),
                      "\" type=\"fixed\">\n    <origin xyz=\"0 0 0\" rpy=\"1.5707963267948966 0 "
                      "-1.5707963267948966\"/>\n    <parent link=\"base\"/>\n    <child link=\"",
                      part.link, "\"/>\n  </joint>\n");
      absl::StrAppend(&semantics, part.link, " static ", part.semantic, "\n");
    } else {
      const bool rev = part.joint_kind == JointKind::kRevolute;
      absl::StrAppend(&joints, "  <joint name=\"joint_", part.link.substr(5), "\" type=\"",
                      rev ? "revolute" : "prismatic", "\">\n    <origin xyz=\"",
                      Vec(Rt * part.joint_origin_in_object), "\" rpy=\"0 0 0\"/>\n    <axis xyz=\"",
                      Vec(Rt * part.axis_in_object), "\"/>\n    <parent link=\"link_0\"/>\n    <child link=\"",
                      part.link, "\"/>\n    <limit lower=\"0\" upper=\"", Fmt(part.upper_limit),
                      "\" effort=\"100\" velocity=\"1\"/>\n  </joint>\n");
      absl::StrAppend(&semantics, part.link, rev ? " hinge " : " slider ", part.semantic, "\n");
    }
  }
  absl::StrAppend(&urdf, joints, "</robot>\n");
  if (absl::Status s = WriteStringToFile(dir + "/mobility.urdf", urdf); !s.ok()) return s;
  if (absl::Status s = WriteStringToFile(dir + "/semantics.txt", semantics); !s.ok()) return s;
  nlohmann::json meta;
  meta["format"] = "e2eaff_object";
  meta["generator_version"] = kGeneratorVersion;
  meta["name"] = obj.name;
  meta["subcategory"] = SubcategoryName(obj.subcategory);
  meta["seed"] = obj.seed;
  meta["target_link"] = obj.target_link;
  meta["scale"] = 1.0;
  meta["parameters"] = obj.parameters;
  if (absl::Status s = WriteStringToFile(dir + "/e2eaff_object.json", meta.dump(2) + "\n"); !s.ok()) return s;
  return absl::OkStatus();
}

// ----------------------------------------------------------------- config --

nlohmann::json GeneratorConfig::ToJson() const {
  nlohmann::json j;
#define E2EAFF_F(name) j[#name] = name;
  E2EAFF_F(height_min_m) E2EAFF_F(height_max_m) E2EAFF_F(width_min_m) E2EAFF_F(width_max_m)
  E2EAFF_F(two_door_width_min_m) E2EAFF_F(depth_min_m) E2EAFF_F(depth_max_m)
  E2EAFF_F(panel_thickness_min_m) E2EAFF_F(panel_thickness_max_m) E2EAFF_F(front_thickness_min_m)
  E2EAFF_F(front_thickness_max_m) E2EAFF_F(plinth_max_m) E2EAFF_F(part_gap_m)
  E2EAFF_F(max_handle_height_m) E2EAFF_F(max_shelves) E2EAFF_F(max_drawers)
  E2EAFF_F(min_drawer_front_height_m) E2EAFF_F(door_open_limit_rad) E2EAFF_F(drawer_travel_min_m)
  E2EAFF_F(drawer_travel_max_m) E2EAFF_F(bar_thickness_min_m) E2EAFF_F(bar_thickness_max_m)
  E2EAFF_F(bar_length_min_m) E2EAFF_F(bar_length_max_m) E2EAFF_F(bar_gap_min_m) E2EAFF_F(bar_gap_max_m)
  E2EAFF_F(knob_neck_min_m) E2EAFF_F(knob_neck_max_m) E2EAFF_F(knob_neck_length_min_m)
  E2EAFF_F(knob_neck_length_max_m) E2EAFF_F(knob_head_min_m) E2EAFF_F(knob_head_max_m)
  E2EAFF_F(knob_head_thickness_min_m) E2EAFF_F(knob_head_thickness_max_m)
#undef E2EAFF_F
  j["door_handle_weights"] = std::vector<double>(door_handle_weights, door_handle_weights + 4);
  j["drawer_handle_weights"] = std::vector<double>(drawer_handle_weights, drawer_handle_weights + 4);
  return j;
}

absl::StatusOr<GeneratorConfig> GeneratorConfig::FromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("GeneratorConfig: expected a JSON object");
  GeneratorConfig c;
  nlohmann::json defaults = c.ToJson();
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!defaults.contains(it.key())) {
      return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: unknown key '", it.key(), "'"));
    }
    if (defaults[it.key()].is_array()) {
      if (!it->is_array() || it->size() != 4) {
        return absl::InvalidArgumentError(
            absl::StrCat("GeneratorConfig: '", it.key(), "' must be an array of 4 numbers"));
      }
      for (const auto& v : *it) {
        if (!v.is_number()) {
          return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: '", it.key(), "' must hold numbers"));
        }
      }
    } else if (!it->is_number()) {
      return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: '", it.key(), "' must be a number"));
    } else if (defaults[it.key()].is_number_integer() && !it->is_number_integer()) {
      return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: '", it.key(), "' must be an integer"));
    }
    defaults[it.key()] = *it;
  }
  const nlohmann::json& d = defaults;
#define E2EAFF_F(name) c.name = d.at(#name).get<decltype(c.name)>();
  E2EAFF_F(height_min_m) E2EAFF_F(height_max_m) E2EAFF_F(width_min_m) E2EAFF_F(width_max_m)
  E2EAFF_F(two_door_width_min_m) E2EAFF_F(depth_min_m) E2EAFF_F(depth_max_m)
  E2EAFF_F(panel_thickness_min_m) E2EAFF_F(panel_thickness_max_m) E2EAFF_F(front_thickness_min_m)
  E2EAFF_F(front_thickness_max_m) E2EAFF_F(plinth_max_m) E2EAFF_F(part_gap_m)
  E2EAFF_F(max_handle_height_m) E2EAFF_F(max_shelves) E2EAFF_F(max_drawers)
  E2EAFF_F(min_drawer_front_height_m) E2EAFF_F(door_open_limit_rad) E2EAFF_F(drawer_travel_min_m)
  E2EAFF_F(drawer_travel_max_m) E2EAFF_F(bar_thickness_min_m) E2EAFF_F(bar_thickness_max_m)
  E2EAFF_F(bar_length_min_m) E2EAFF_F(bar_length_max_m) E2EAFF_F(bar_gap_min_m) E2EAFF_F(bar_gap_max_m)
  E2EAFF_F(knob_neck_min_m) E2EAFF_F(knob_neck_max_m) E2EAFF_F(knob_neck_length_min_m)
  E2EAFF_F(knob_neck_length_max_m) E2EAFF_F(knob_head_min_m) E2EAFF_F(knob_head_max_m)
  E2EAFF_F(knob_head_thickness_min_m) E2EAFF_F(knob_head_thickness_max_m)
#undef E2EAFF_F
  for (int i = 0; i < 4; ++i) {
    c.door_handle_weights[i] = d.at("door_handle_weights")[i].get<double>();
    c.drawer_handle_weights[i] = d.at("drawer_handle_weights")[i].get<double>();
  }
  if (absl::Status s = c.Validate(); !s.ok()) return s;
  return c;
}

absl::Status GeneratorConfig::Validate() const {
  struct R { const char* name; double lo, hi; };
  const R ranges[] = {
      {"height", height_min_m, height_max_m}, {"width", width_min_m, width_max_m},
      {"depth", depth_min_m, depth_max_m}, {"panel_thickness", panel_thickness_min_m, panel_thickness_max_m},
      {"front_thickness", front_thickness_min_m, front_thickness_max_m},
      {"drawer_travel", drawer_travel_min_m, drawer_travel_max_m},
      {"bar_thickness", bar_thickness_min_m, bar_thickness_max_m}, {"bar_length", bar_length_min_m, bar_length_max_m},
      {"bar_gap", bar_gap_min_m, bar_gap_max_m}, {"knob_neck", knob_neck_min_m, knob_neck_max_m},
      {"knob_neck_length", knob_neck_length_min_m, knob_neck_length_max_m},
      {"knob_head", knob_head_min_m, knob_head_max_m},
      {"knob_head_thickness", knob_head_thickness_min_m, knob_head_thickness_max_m}};
  for (const R& r : ranges) {
    if (!(std::isfinite(r.lo) && std::isfinite(r.hi) && r.lo > 0 && r.lo <= r.hi)) {
      return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: need 0 < ", r.name, "_min_m <= ", r.name,
                                                     "_max_m, got ", r.lo, " and ", r.hi));
    }
  }
  if (height_min_m < 0.25) return absl::InvalidArgumentError("GeneratorConfig: height_min_m must be >= 0.25");
  if (width_min_m < 0.2) return absl::InvalidArgumentError("GeneratorConfig: width_min_m must be >= 0.2");
  if (depth_min_m < 0.15) return absl::InvalidArgumentError("GeneratorConfig: depth_min_m must be >= 0.15");
  if (two_door_width_min_m < width_min_m || two_door_width_min_m > width_max_m) {
    return absl::InvalidArgumentError("GeneratorConfig: two_door_width_min_m must lie in [width_min_m, width_max_m]");
  }
  if (!(part_gap_m > 0 && part_gap_m < 0.02)) return absl::InvalidArgumentError("GeneratorConfig: part_gap_m must be in (0, 0.02)");
  if (!(plinth_max_m >= 0 && plinth_max_m < 0.2)) return absl::InvalidArgumentError("GeneratorConfig: plinth_max_m must be in [0, 0.2)");
  if (!(max_handle_height_m > 0.2)) return absl::InvalidArgumentError("GeneratorConfig: max_handle_height_m must be > 0.2");
  if (max_shelves < 0 || max_shelves > 8) return absl::InvalidArgumentError("GeneratorConfig: max_shelves must be in [0, 8]");
  if (max_drawers < 1 || max_drawers > 8) return absl::InvalidArgumentError("GeneratorConfig: max_drawers must be in [1, 8]");
  if (!(min_drawer_front_height_m >= 0.05)) return absl::InvalidArgumentError("GeneratorConfig: min_drawer_front_height_m must be >= 0.05");
  if (!(door_open_limit_rad > 0.1 && door_open_limit_rad <= 3.0)) return absl::InvalidArgumentError("GeneratorConfig: door_open_limit_rad must be in (0.1, 3]");
  for (int i = 0; i < 2; ++i) {
    const double* w = i == 0 ? door_handle_weights : drawer_handle_weights;
    double sum = 0;
    for (int k = 0; k < 4; ++k) {
      if (!(w[k] >= 0 && std::isfinite(w[k]))) {
        return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: ", i == 0 ? "door" : "drawer",
                                                       "_handle_weights[", k, "] must be >= 0"));
      }
      sum += w[k];
    }
    if (sum <= 0) return absl::InvalidArgumentError(absl::StrCat("GeneratorConfig: ", i == 0 ? "door" : "drawer", "_handle_weights must not all be 0"));
  }
  return absl::OkStatus();
}

}  // namespace e2eaff::assets
