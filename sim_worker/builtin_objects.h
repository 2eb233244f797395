// Small box-built cabinets of every subcategory, made in code, for tests,
// benchmarks and the CLI when no asset directory is given. They follow the
// TaskObject conventions of assets/task_object.h: object front faces +x (the
// front plane of the carcass is x = 0), q = 0 closed, q grows as the part
// opens; bar handles stand on two posts with a 4 cm gap behind the bar.
//
// Part frames: door — origin on the hinge line at the bottom of the door,
// axes parallel to the object's when closed, the door's outer face at
// x = thickness, handle bar vertical; drawer — origin at the centre of the
// bottom edge of the front panel's back face, handle bar horizontal (along y).
// Pure functions; each call builds a new object.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "assets/task_object.h"

namespace e2eaff::sim {

struct BuiltinCabinetOptions {
  double width_m = 0.5, height_m = 0.6, depth_m = 0.4;
  double panel_m = 0.02;   // wall and door thickness
  double door_open_limit_rad = 1.5;
  double drawer_open_limit_m = 0.3;
  bool with_meshes = true;  // also fill PartGeometry::meshes (12 triangles per box)
};

// Only the six generated subcategories (not kUnknown).
std::shared_ptr<assets::TaskObject> MakeBuiltinCabinet(
    assets::Subcategory subcategory, const BuiltinCabinetOptions& options = {});

// A cabinet of the assets' generator with bar handles on every part (the
// handles the scripted grasp and hook are made for), written in PartNet
// layout to `root_dir`/gen_<subcategory>_<seed> and loaded back, so it goes
// through the same loader as real assets. The target part is the
// generator's target link. Errors name the failing step.
absl::StatusOr<std::shared_ptr<const assets::TaskObject>> MakeGeneratedBarCabinet(
    assets::Subcategory subcategory, uint64_t seed, const std::string& root_dir);

}  // namespace e2eaff::sim
