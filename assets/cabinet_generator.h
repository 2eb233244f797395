// Procedural StorageFurniture generator for the six subcategories of
// method.md §9, written in the PartNet-Mobility layout so that the same loader
// (partnet_loader.h) reads generated and real objects.
//
// Object frame (the URDF's `base` link): metres, z up, the object stands on
// z = 0, its front face lies at x = 0 and faces +x, y spans the width.
// "Left"/"right" are as seen by someone standing in front of the object
// (at +x, looking toward -x): left is -y, right is +y. A "left" door is hinged
// at its left (-y) edge.
//
// URDF layout (mirrors PartNet-Mobility, so the method's part-frame rules carry
// over): `base` (empty) --fixed, rpy (pi/2, 0, -pi/2)--> `link_0` (the frame,
// semantics `static cabinet_frame`). Each door / drawer `link_k` hangs off
// link_0 with an identity-rotation joint frame, i.e. in PartNet's raw y-up
// coordinates: raw x = object -y, raw y = object +z (so a door hinge axis is
// raw (0, +-1, 0) and open_dir = sign of its y), raw z = object -x. Joint
// limits are [0, open] with q = 0 closed. Every part is a union of axis-aligned
// boxes (closed 12-triangle meshes, one OBJ per box in textured_objs/), which
// are also the URDF's <collision><box> elements. Handle bars and knob heads are
// visuals whose names contain "handle"; the standoff posts and knob necks are
// not named "handle", so the handle point (mean centre of the handle meshes) is
// the centre of the bar / knob head, the spot a finger hooks.
//
// Determinism: output bytes depend only on (subcategory, seed, config); uniform
// numbers come from std::mt19937_64 bits, never std::*_distribution.
// Thread-compatible (no global state).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "assets/task_object.h"

namespace e2eaff::assets {

inline constexpr int kGeneratorVersion = 1;

enum class HandleKind { kVerticalBar, kHorizontalBar, kKnob, kNone };
std::string HandleKindName(HandleKind k);  // "vertical_bar", ..., "none"

// Ranges are inclusive [min, max]; uniform draws. Lengths in metres.
struct GeneratorConfig {
  double height_min_m = 0.40, height_max_m = 1.20;
  double width_min_m = 0.30, width_max_m = 1.00;
  double two_door_width_min_m = 0.50;  // two doors need room for two handles
  double depth_min_m = 0.35, depth_max_m = 0.60;
  double panel_thickness_min_m = 0.012, panel_thickness_max_m = 0.025;
  double front_thickness_min_m = 0.015, front_thickness_max_m = 0.025;
  double plinth_max_m = 0.08;          // kick board height drawn in [0, max]
  double part_gap_m = 0.003;           // clearance between a moving part and the rest
  double max_handle_height_m = 1.00;   // target handle stays within a Franka's reach
  int max_shelves = 3;
  int max_drawers = 4;
  double min_drawer_front_height_m = 0.10;
  double door_open_limit_rad = 1.57;
  double drawer_travel_min_m = 0.30, drawer_travel_max_m = 0.40;
  // Handle kind weights (vertical bar, horizontal bar, knob, none).
  double door_handle_weights[4] = {0.45, 0.2, 0.25, 0.10};
  double drawer_handle_weights[4] = {0.1, 0.6, 0.25, 0.05};
  // Bar handles: bar on two standoff posts with a gap a finger can hook.
  double bar_thickness_min_m = 0.012, bar_thickness_max_m = 0.020;
  double bar_length_min_m = 0.08, bar_length_max_m = 0.16;
  double bar_gap_min_m = 0.030, bar_gap_max_m = 0.045;  // panel to bar back
  // Knobs: square neck then a square head.
  double knob_neck_min_m = 0.010, knob_neck_max_m = 0.014;
  double knob_neck_length_min_m = 0.020, knob_neck_length_max_m = 0.030;
  double knob_head_min_m = 0.028, knob_head_max_m = 0.040;
  double knob_head_thickness_min_m = 0.012, knob_head_thickness_max_m = 0.020;

  // Rejects unknown keys and bad values (min > max, non-positive sizes, ...),
  // naming the field.
  static absl::StatusOr<GeneratorConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
  absl::Status Validate() const;
};

// One axis-aligned box of a part, in the object frame at the closed state.
struct GenBox {
  std::string name;  // unique within the part; contains "handle" for handles
  Eigen::Vector3d center_in_object = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Zero();
  bool is_handle = false;
};

struct GenPart {
  std::string link;            // "link_0", ...
  bool is_static = true;       // the frame
  JointKind joint_kind = JointKind::kRevolute;
  std::string semantic;        // "cabinet_frame", "rotation_door", "drawer"
  Eigen::Vector3d joint_origin_in_object = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_in_object = Eigen::Vector3d::UnitZ();  // q > 0 opens
  double upper_limit = 0.0;
  HandleKind handle = HandleKind::kNone;
  std::vector<GenBox> boxes;
};

struct GeneratedObject {
  std::string name;
  Subcategory subcategory = Subcategory::kUnknown;
  uint64_t seed = 0;
  std::string target_link;
  std::vector<GenPart> parts;  // parts[0] is the frame
  nlohmann::json parameters;   // drawn dimensions, for e2eaff_object.json
};

absl::StatusOr<GeneratedObject> GenerateCabinet(Subcategory subcategory, uint64_t seed,
                                                const std::string& name,
                                                const GeneratorConfig& config = {});

// Writes `object_dir`/{mobility.urdf, semantics.txt, e2eaff_object.json,
// textured_objs/*.obj}. The directory is created (parents too); existing files
// of the same names are overwritten. Errors name the file.
absl::Status WriteGeneratedObject(const GeneratedObject& object, const std::string& object_dir);

// Largest interpenetration depth (m) between boxes of different parts at the
// closed state (0 when parts at most touch), and the offending pair's names.
double MaxInterPartPenetration(const GeneratedObject& object, std::string* worst_pair = nullptr);

}  // namespace e2eaff::assets
