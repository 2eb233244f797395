// PartNet-Mobility object loader: one TaskObject per target link of an object
// directory (mobility.urdf + semantics.txt + textured_objs/*.obj), for real
// PartNet-Mobility objects and for generated ones (cabinet_generator.h).
//
// Rules (method.md §9):
//  - Target links: semantics `hinge rotation_door` (door; URDF joint must be
//    revolute) and `slider drawer` (drawer; prismatic). Every other joint is
//    fixed at its closed position (0 clamped into [lower, upper]).
//  - Object frame = the URDF root link (`base`), scaled by `scale` (0.7 for
//    PartNet-Mobility; an `e2eaff_object.json` with a "scale" field overrides
//    it, generated objects say 1.0). Prismatic limits scale too.
//  - Normalised q (task_object.h): the closed position is the joint limit
//    nearer 0; if that is the upper limit the axis is flipped. q_open_limit =
//    upper - lower (x scale for prismatic).
//  - Part frame = the target link's frame at the closed position. The target's
//    geometry is that link and its descendants, in the part frame; the body is
//    every other link, in the object frame.
//  - Geometry: visual meshes (collision meshes when a link has no visual mesh)
//    become PartGeometry.meshes; <collision><box> elements become
//    PartGeometry.boxes (empty for real objects, which carry mesh collision).
//  - Handle: visuals whose name or mesh file name contains "handle" (any case)
//    on the target; handle_in_part = mean of their bounding-box centres.
//  - open_dir: sign of the vertical (object z) component of the normalised
//    hinge axis; for PartNet's y-up link frames this is the sign of the
//    hinge axis' y, as the method says. 1 for drawers.
//  - content_hash: SHA-256 over every file read (URDF, semantics, metadata,
//    meshes) with relative paths.
// Errors: a whole-object failure (malformed XML / bad attribute as reported by
// urdfdom, missing or empty mesh, missing semantics) is a Status naming the
// object directory and the problem. A target link that cannot be used (wrong
// or unsupported joint type, bad limit, no geometry) is skipped and its reason
// listed in ObjectLoadResult::problems; an object with no usable target link
// is an error listing them. LoadPartNetDirectory never fails because of one
// bad object: it reports it and loads the rest.
// Threading: safe to call from several threads (urdfdom's console output is
// captured under a process-wide mutex).
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "assets/task_object.h"

namespace e2eaff::assets {

struct LoaderOptions {
  double scale = 0.7;  // PartNet-Mobility scale of method.md §9
  bool use_object_json_scale = true;
  // Only build this target link (empty: every target link).
  std::string only_link;
};

struct ObjectLoadResult {
  std::vector<TaskObject> objects;
  std::vector<std::string> problems;  // skipped target links, with reasons
};

absl::StatusOr<ObjectLoadResult> LoadPartNetObject(const std::string& object_dir,
                                                   const LoaderOptions& options = {});

struct ObjectProblem {
  std::string object_dir;
  std::string reason;
};

struct DirectoryLoadResult {
  std::vector<TaskObject> objects;
  std::vector<ObjectProblem> problems;
};

// Every immediate subdirectory of `root` that holds a mobility.urdf, in
// sorted name order. NotFound only if `root` itself is not a directory.
absl::StatusOr<DirectoryLoadResult> LoadPartNetDirectory(const std::string& root,
                                                         const LoaderOptions& options = {});

}  // namespace e2eaff::assets
