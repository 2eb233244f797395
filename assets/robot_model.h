// The robot of the method: a Franka Panda on an x/y sliding base
// (franka_panda.md, method.md §3), as data (RobotModel) and as URDF text.
//
// Contract:
//  - MakePandaModel() returns the complete model: 12 joints (base_x, base_y,
//    joint1..7 revolute, two fixed joints flange/hand, finger1/2 prismatic),
//    limits, efforts, velocities, masses, inertias (simple solids fitted to the
//    link shapes), armature per arm joint, reflected mass per finger, collision
//    primitives per link, the hand tip and the finger point clouds.
//  - PandaUrdf(model) writes URDF text that urdfdom parses; the simulator builds
//    its Simbody tree from that text (kinematics, inertials, limits) and takes
//    from RobotModel what URDF has no field for (armature, reflected mass,
//    capsule primitives, hand tip, finger clouds).
//  - Pure functions, thread-safe, no I/O.
//
// Frames and units: metres, radians, kg, kg·m², N, N·m. Every link frame is
// its URDF joint frame (child frame = joint frame). The model's root link
// "robot_root" is the robot root frame of method.md §4; the base sliders move
// link "panda_link0" in that frame. Hand frame (link "panda_hand"): z towards
// the fingers (approach), the fingers slide along ±y.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace e2eaff::assets {

enum class RobotJointType { kFixed, kRevolute, kPrismatic };

struct RobotJoint {
  std::string name;
  RobotJointType type = RobotJointType::kFixed;
  std::string parent;  // link names
  std::string child;
  Eigen::Vector3d origin_xyz = Eigen::Vector3d::Zero();  // in the parent frame
  Eigen::Vector3d origin_rpy = Eigen::Vector3d::Zero();  // URDF roll-pitch-yaw
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();       // unit, joint frame
  double lower = 0.0, upper = 0.0;  // rad or m
  double effort = 0.0;              // N·m or N
  double velocity = 0.0;            // rad/s or m/s
  // Reflected rotor inertia about the axis (kg·m², revolute) or reflected mass
  // along it (kg, prismatic). Not a URDF field.
  double armature = 0.0;
};

// A capsule: the set of points within radius_m of the segment a–b (a == b is a
// sphere), in the link frame.
struct CollisionCapsule {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
};

struct RobotLink {
  std::string name;
  double mass_kg = 0.0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();             // link frame
  Eigen::Matrix3d inertia_com = Eigen::Matrix3d::Zero();     // about com, link axes
  std::vector<CollisionCapsule> capsules;                    // link frame
};

struct RobotModel {
  std::vector<RobotLink> links;    // links[0] is the root "robot_root"
  std::vector<RobotJoint> joints;  // in tree order (parent before child)
  // The 11 actuated DOFs in action order: base_x, base_y, joint1..7,
  // finger1, finger2 (method.md §3). The first 9 are PD-controlled.
  std::array<std::string, 11> actuated_joints;
  std::string hand_link = "panda_hand";
  std::string finger_links[2] = {"panda_leftfinger", "panda_rightfinger"};
  double hand_tip_offset_m = 0.13;  // hand tip = hand origin + offset · z_hand
  // 32 surface points per finger, in the finger's frame (method.md §4).
  std::vector<Eigen::Vector3d> finger_cloud[2];

  const RobotLink* FindLink(const std::string& name) const;
  const RobotJoint* FindJoint(const std::string& name) const;
  // Default pose of the 11 actuated DOFs: 0.3·(lower+upper) for the first 9,
  // fingers open (their upper limit).
  std::array<double, 11> DefaultPose() const;
};

struct PandaOptions {
  double arm_armature_kgm2 = 0.1;   // per arm joint (franka_panda.md)
  double finger_reflected_mass_kg = 0.2;
  double base_range_m = 0.3;        // base sliders within ±range
  double base_effort_n = 100.0;
  double base_link_mass_kg = 5.0;   // each slider carriage (project choice)
  double link0_mass_kg = 2.0;       // pedestal (project choice)
  double hand_tip_offset_m = 0.13;
  int finger_cloud_points = 32;
};

RobotModel MakePandaModel(const PandaOptions& options = PandaOptions());

// URDF text of the model (no visuals; collision capsules are in RobotModel).
std::string PandaUrdf(const RobotModel& model);

}  // namespace e2eaff::assets
