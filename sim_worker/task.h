// Rewards and success of the four tasks (method.md §2, §5), as pure functions
// of the quantities they depend on, so that tests can check them on
// hand-built states and the learner can recompute any term.
//
// Conventions: all vectors in the world frame. Hand axes are the columns of
// hand_rotation (x_hand, y_hand, z_hand of the robot's "panda_hand" frame:
// z = approach, fingers slide along ±y); part axes are the columns of
// part_rotation (the target part's frame, assets/task_object.h). q is the
// normalised target joint position (0 = closed). Thread-safe, no state.
#pragma once

#include <optional>

#include <Eigen/Core>

#include "sim_worker/config.h"

namespace e2eaff::sim {

struct RewardInputs {
  Eigen::Vector3d hand_tip = Eigen::Vector3d::Zero();
  Eigen::Vector3d handle = Eigen::Vector3d::Zero();  // handle position, world
  Eigen::Matrix3d hand_rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d part_rotation = Eigen::Matrix3d::Identity();
  double q = 0.0;
  double open_dir = 1.0;
  bool has_handle = true;
  double finger_action[2] = {0.0, 0.0};  // this step's finger actions in [−1, 1]
  bool grasped = false;  // StepResult::grasped of this step (shapings "grasp_gated", "held")
  std::optional<Eigen::Vector3d> max_point;  // MP in world, if the learner gave one
};

// Every term of the reward; total = sum of the weighted terms.
struct RewardTerms {
  double d = 0.0;          // ‖hand tip − handle‖, m
  double dist = 0.0;       // dist(d), doubled within the threshold
  double dist_term = 0.0;  // dist (× has_handle for the close tasks)
  double align_a = 0.0;    // alignment products a and b
  double align_b = 0.0;
  double rot = 0.0;        // 0.5·(sgn(a)a² + sgn(b)b²)
  double rot_term = 0.0;   // rot_weight · rot
  double q_term = 0.0;     // q_weight · q
  double grip = 0.0;       // −(a_finger1 + a_finger2) (open door)
  double grip_term = 0.0;  // grip_weight · grip
  double offset = 0.0;     // reward_offset (+ grasp_bonus while grasped, shapings "grasp_gated", "held")
  double d_mp = 0.0;       // ‖hand tip − MP‖ (0 without MP)
  double mpr_term = 0.0;   // mpr_weight · dist(d_mp, mpr_threshold) (0 without MP)
  double total = 0.0;
};

// dist(d) = (1/(1+d²))², doubled when d ≤ threshold.
double DistReward(double d, double threshold);
RewardTerms ComputeReward(const TaskConfig& config, const RewardInputs& in);
// Close tasks: |q − 0| < tolerance; open tasks: q > threshold.
bool SuccessAt(const TaskConfig& config, double q);

}  // namespace e2eaff::sim
