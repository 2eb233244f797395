// One task object: an articulated object with exactly one target joint (a door
// hinge or a drawer slide), everything else rigid. Immutable once loaded and
// shared by every environment that uses it (the "model" of MuJoCo's
// model/data split; the simulator keeps the per-environment state).
//
// Frames and units:
//  - object frame: the object's root link, metres, after the catalogue scale
//    (0.7 for PartNet-Mobility). The object's front faces +x.
//  - part frame: the target link's frame. Its pose in the object frame is
//    part_in_object(q) = joint_in_object * Motion(joint_axis_in_joint, q), where
//    Motion is a rotation about (revolute) or translation along (prismatic)
//    the axis. As in URDF, the child link's frame is the joint frame; the
//    loader folds the closed position into joint_in_object and flips the axis
//    where needed, so that:
//  - q is normalised so that q = 0 is the closed state and q grows as the part
//    opens: q in [q_lower_closed (= 0), q_upper_open], rad or m.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/labeled_cloud.h"

namespace e2eaff::assets {

enum class JointKind { kRevolute, kPrismatic };
enum class Split { kTrain, kTest };

// The six generated subcategories of method.md §9; real PartNet-Mobility
// objects are labelled with the closest one or kUnknown.
enum class Subcategory {
  kOneDoorLeft,
  kOneDoorRight,
  kTwoDoorLeft,
  kTwoDoorRight,
  kDrawerNoDoor,
  kDrawerWithDoor,
  kUnknown,
};

// An oriented box used for collision: centre and axes given by box_in_frame.
struct CollisionBox {
  Eigen::Isometry3d box_in_frame = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Zero();
};

// A closed or open triangle mesh in a part's frame (visual or collision).
struct PartMesh {
  std::string name;  // e.g. the OBJ file stem or group ("handle_0").
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
};

// Geometry of one rigid part in its own frame.
struct PartGeometry {
  std::vector<CollisionBox> boxes;    // fast collision (generated objects)
  std::vector<PartMesh> meshes;       // surface for clouds and mesh collision
};

struct TaskObject {
  std::string id;           // unique in a catalogue, e.g. "gen_00012_link_1"
  std::string object_name;  // the object directory's name
  std::string target_link;  // URDF link name of the target part
  std::string asset_dir;    // absolute path of the object directory
  std::string content_hash; // hex hash of every file the object was read from
  Subcategory subcategory = Subcategory::kUnknown;
  JointKind joint_kind = JointKind::kRevolute;

  PartGeometry body;    // all non-target links, in the object frame
  PartGeometry target;  // the target link, in the part frame

  Eigen::Isometry3d joint_in_object = Eigen::Isometry3d::Identity();
  Eigen::Vector3d joint_axis = Eigen::Vector3d::UnitZ();  // unit, joint frame
  double q_open_limit = 0.0;  // upper limit of the normalised q (rad or m)

  bool has_handle = false;
  Eigen::Vector3d handle_in_part = Eigen::Vector3d::Zero();  // metres
  double open_dir = 1.0;  // sign of the hinge axis' y (1 for drawers)

  Eigen::Vector3d bounds_min_in_object = Eigen::Vector3d::Zero();
  Eigen::Vector3d bounds_max_in_object = Eigen::Vector3d::Zero();

  // Pose of the target part in the object frame at normalised q.
  Eigen::Isometry3d PartInObject(double q) const;
};

// The target part's handle as diagnostics group it: "none" without a handle
// mesh (has_handle false), "knob" when a target mesh named like a handle also
// names a knob (the generator's "handle_knob"), "vertical_bar" or
// "horizontal_bar" for a mesh named like a bar (the generator's "handle_bar"),
// by its longer extent in the object frame at q = 0 (z up, y across the front
// face; "bar" when the two are equal), "other" for a handle whose mesh names say
// neither (real PartNet-Mobility objects name them just "handle").
std::string HandleKindOf(const TaskObject& t);

}  // namespace e2eaff::assets
