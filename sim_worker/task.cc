#include "sim_worker/task.h"

#include <cmath>

namespace e2eaff::sim {
namespace {
double SignedSquare(double x) { return x >= 0 ? x * x : -x * x; }
}  // namespace

double DistReward(double d, double threshold) {
  const double base = 1.0 / (1.0 + d * d);
  const double v = base * base;
  return d <= threshold ? 2.0 * v : v;
}

RewardTerms ComputeReward(const TaskConfig& c, const RewardInputs& in) {
  RewardTerms t;
  t.d = (in.hand_tip - in.handle).norm();
  t.dist = DistReward(t.d, c.dist_threshold);
  const Eigen::Vector3d xh = in.hand_rotation.col(0), yh = in.hand_rotation.col(1);
  const Eigen::Vector3d xp = in.part_rotation.col(0), yp = in.part_rotation.col(1);
  switch (c.task) {
    case Task::kCloseDoor:
    case Task::kPushDrawer:
      t.dist_term = t.dist * (in.has_handle ? 1.0 : 0.0);
      t.align_a = yh.dot(yp);
      t.align_b = -xh.dot(xp) * in.open_dir;
      break;
    case Task::kOpenDoor:
      t.dist_term = t.dist;
      t.align_a = yh.dot(xp);
      t.align_b = xh.dot(yp);
      break;
    case Task::kPullDrawer:
      t.dist_term = t.dist;
      t.align_a = yh.dot(yp);
      t.align_b = -xh.dot(xp);
      break;
  }
  t.rot = 0.5 * (SignedSquare(t.align_a) + SignedSquare(t.align_b));
  t.rot_term = c.rot_weight * t.rot;
  t.q_term = c.q_weight * in.q;
  t.grip = -(in.finger_action[0] + in.finger_action[1]);
  t.grip_term = c.grip_weight * t.grip;
  t.offset = c.reward_offset;
  if ((c.shaping == "grasp_gated" || c.shaping == "held") && !IsCloseTask(c.task)) {
    // Opening pays double while held (and, with "held", nothing otherwise);
    // the fingers are paid to stay open on the way and to close at the
    // handle; holding earns a bonus.
    if (in.grasped) t.q_term *= 2.0;
    else if (c.shaping == "held") t.q_term = 0.0;
    if (t.d > c.dist_threshold) t.grip_term = -t.grip_term;
    if (in.grasped) t.offset += c.grasp_bonus;
  }
  if (in.max_point.has_value()) {
    t.d_mp = (in.hand_tip - *in.max_point).norm();
    t.mpr_term = c.mpr_weight * DistReward(t.d_mp, c.mpr_threshold);
  }
  t.total = t.dist_term + t.rot_term + t.q_term + t.grip_term + t.offset + t.mpr_term;
  return t;
}

bool SuccessAt(const TaskConfig& c, double q) {
  if (IsCloseTask(c.task)) return std::abs(q) < c.success_tolerance;
  return q > c.success_threshold;
}

}  // namespace e2eaff::sim
