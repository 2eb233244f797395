// Observation assembly from poses (method.md §4, §5, §7), torch-free.
//
// PreparedObject: an object's canonical cloud reduced once by a
// deterministic farthest-point sampling (start index 0) to
// ObservationConfig::object_points, keeping the frames of
// geometry::LabeledCloud (target points in the part frame, others in the
// object frame), plus its closed-state object-frame cloud for the contact
// predictor (target points moved by part_in_object_closed).
//
// AssembleObservation writes one environment's observation:
//   cloud[P*6], P = object_points + 2*finger_points, per point
//     (x, y, z) = world position - robot root, target mask, affordance
//     (map value x mask, or 0 when the channel is off), finger flag;
//   state[state_dim (+ one-hot)]: dims 0..42 from the simulator (33..41, the
//     previous action, zeroed when !previous_actions), 43..45 =
//     root - MP, 46..48 = MP - hand tip (zeros when MPO is off), then the
//     task one-hot (multi-task), then (episode_progress_steps > 0) the
//     episode's progress in [0, 1]; every value clipped to +-clip.
// It returns the max point MP (world frame): the mean world position of the
// object points whose affordance (x mask) is >= max - mp_window.
// MaxPointReward: c * dist(|hand tip - MP|), dist(d) = (1/(1+d^2))^2,
// doubled when d <= threshold (method.md §5).
// Poses are world-frame (position in metres, unit quaternion w,x,y,z; it is
// normalised here). Threading: pure functions; PreparedObject is immutable.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "learner/config.h"

namespace e2eaff::learner {

struct Pose {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();  // w,x,y,z
};

// The simulator-side state of one environment at one step.
struct EnvState {
  Pose object, part, finger1, finger2;                 // world frame
  Eigen::Vector3f root_position = Eigen::Vector3f::Zero();  // robot root, world
  Eigen::Vector3f hand_tip = Eigen::Vector3f::Zero();       // world (§3)
  std::array<float, 43> state{};                       // dims 0..42 of §4
  // The episode's step counter (EnvStep.episode_step; episode_length at the
  // state that ended it), for ObservationConfig::episode_progress_steps.
  int episode_step = 0;
};

// State dims of the previous action (method.md §4; ObservationConfig::previous_actions).
constexpr int kPreviousActionFirstDim = 33;
constexpr int kPreviousActionDims = 9;

struct PreparedObject {
  geometry::Points points;          // object_points, mixed frames as LabeledCloud
  std::vector<uint8_t> on_target;   // 1 = target part point
  geometry::Points closed_in_object;  // CP input frame (closed state)
  std::vector<float> mask_f;        // on_target as float
};

// Deterministic farthest point sampling (geometry::FarthestPointSample: start
// 0, ties -> lowest index); empty on invalid input.
std::vector<int32_t> FarthestPointIndices(const geometry::Points& points, int k);

absl::StatusOr<PreparedObject> PrepareObject(const geometry::LabeledCloud& cloud,
                                             const Eigen::Isometry3f& part_in_object_closed, int object_points);

struct ObservationSwitches {
  bool affordance_channel = true;
  bool mpo = true;
  int task_index = -1;  // >= 0: one-hot of width num_tasks appended
  int num_tasks = 0;
  // >= 0: state[progress_dim] = episode progress (episode_progress_steps > 0).
  int progress_dim = -1;
};

// fingers: finger1 then finger2 points in their finger frames
// (finger_points each). map: per-point affordance of the object (size
// object_points; values for fixed points are ignored). Writes cloud and
// state (sizes as above); returns MP.
Eigen::Vector3f AssembleObservation(const ObservationConfig& config, const PreparedObject& object,
                                    const std::vector<float>& map, const geometry::Points& finger1,
                                    const geometry::Points& finger2, const EnvState& env,
                                    const ObservationSwitches& sw, float* cloud, float* state);

// Only the max point (same definition as above) without assembling.
Eigen::Vector3f MaxPoint(const ObservationConfig& config, const PreparedObject& object,
                         const std::vector<float>& map, const EnvState& env);

float MaxPointReward(const RewardConfig& config, const Eigen::Vector3f& hand_tip, const Eigen::Vector3f& mp);

// Checks an EnvState for non-finite values and zero quaternions; the message
// names `where` (e.g. "envs[3].now").
absl::Status ValidateEnvState(const EnvState& env, const std::string& where);

}  // namespace e2eaff::learner
