#include "sim_worker/controllers.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/status/status.h"

namespace e2eaff::sim {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

double Uniform(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

class RandomController : public Controller {
 public:
  RandomController(uint64_t seed, double scale) : rng_(seed), scale_(scale) {}
  std::vector<double> Act(const Env& env) override {
    std::vector<double> a(env.action_dim());
    for (double& x : a) x = scale_ * (2.0 * Uniform(rng_) - 1.0);
    return a;
  }

 private:
  std::mt19937_64 rng_;
  double scale_;
};

// Builds an EE action that moves the control point (hand origin + offset·z)
// toward `point` with hand rotation `rot`, saturating at full speed. The
// error is taken from the pose predicted `lead_s` ahead from the hand's
// velocity (the PD-tracked targets lag the commands by about kd/kp = 0.1 s).
// The base follows the tip error slowly (`base_gain`, 1/s) for reach.
std::vector<double> EeAction(const Env& env, const Vector3d& point, const Matrix3d& rot,
                             double offset, double gripper, double gain = 4.0,
                             double base_gain = 1.5) {
  std::vector<double> a(kEeActionDim, 0.0);
  if (env.config().control.mode != ControlMode::kEndEffector) return std::vector<double>(env.action_dim(), 0.0);
  const Observation& o = env.observation();
  const double lead_s = 0.1;
  const double tip_off = env.robot().hand_tip_offset_m;
  const Vector3d tip_des = point + (tip_off - offset) * rot.col(2);
  const ControlConfig& c = env.config().control;
  const Vector3d v_hand(o.state[27], o.state[28], o.state[29]);
  const Vector3d w_hand(o.state[30], o.state[31], o.state[32]);
  const Vector3d e = tip_des - (o.hand_tip.position + lead_s * v_hand);
  Vector3d v = gain * e / c.ee_max_linear_mps;
  if (v.norm() > 1.0) v /= v.norm();
  const Matrix3d R = o.hand.rotation.toRotationMatrix();
  const Eigen::AngleAxisd err(rot * R.transpose());
  Vector3d w = (6.0 * err.angle() * err.axis() - 0.6 * w_hand) / c.ee_max_angular_rps;
  if (w.norm() > 1.0) w /= w.norm();
  for (int k = 0; k < 3; ++k) a[2 + k] = v[k], a[5 + k] = w[k];
  // Base: follows the tip error slowly (the root frame faces −x: root x =
  // −world x, root y = −world y), which buys reach for far goals.
  const Vector3d e_tip = tip_des - o.hand_tip.position;
  const double per_action = c.control_dt_s * c.action_scale;  // m of target per unit action
  a[0] = std::clamp(-base_gain * e_tip.x() * c.control_dt_s / per_action, -1.0, 1.0);
  a[1] = std::clamp(-base_gain * e_tip.y() * c.control_dt_s / per_action, -1.0, 1.0);
  a[8] = gripper;
  return a;
}

// Hand frame with z along `z` and y along ±y_hint (the gripper is symmetric
// under a half turn about z: the sign nearer the current y_hand is taken).
Matrix3d FrameFromZY(const Vector3d& z, const Vector3d& y_hint,
                     const Vector3d& current_y = Vector3d::Zero()) {
  const Vector3d zz = z.normalized();
  Vector3d y = (y_hint - y_hint.dot(zz) * zz).normalized();
  if (y.dot(current_y) < 0) y = -y;
  Matrix3d R;
  R.col(0) = y.cross(zz);
  R.col(1) = y;
  R.col(2) = zz;
  return R;
}

class RamController : public Controller {
 public:
  RamController(const Vector3d& target, double gripper) : target_(target), gripper_(gripper) {}
  std::vector<double> Act(const Env& env) override {
    const Matrix3d R = env.observation().hand.rotation.toRotationMatrix();
    return EeAction(env, target_, R, env.robot().hand_tip_offset_m, gripper_, 1e3, 0.0);
  }

 private:
  Vector3d target_;
  double gripper_;
};

// Half thickness of the handle bar along the part's front normal.
double HandleHalfDepth(const Env& env) {
  const assets::TaskObject& obj = env.object();
  const Eigen::Matrix3d closed_r = env.object_in_world().linear() * obj.joint_in_object.linear();
  const Vector3d n_part = closed_r.transpose() * Vector3d::UnitX();
  for (const auto& b : obj.target.boxes) {
    const Vector3d local = b.box_in_frame.inverse() * obj.handle_in_part;
    if ((local.cwiseAbs().array() <= b.half_extents_m.array() + 1e-6).all()) {
      const Vector3d n_box = b.box_in_frame.linear().transpose() * n_part;
      return n_box.cwiseAbs().dot(b.half_extents_m);
    }
  }
  return 0.01;
}

class ScriptedController : public Controller {
 public:
  explicit ScriptedController(Script s) : script_(s) {}
  void Reset() override { phase_ = 0; phase_steps_ = 0; }
  std::vector<double> Act(const Env& env) override {
    const Observation& o = env.observation();
    const Vector3d n = PartFrontNormal(env);
    const Vector3d handle = env.handle_in_world();
    const Vector3d up = Vector3d::UnitZ();
    const Vector3d bar = HandleBarAxis(env);
    const Matrix3d R = o.hand.rotation.toRotationMatrix();
    auto control_point = [&](double off) {
      return Vector3d(o.hand.position + off * R.col(2));
    };
    ++phase_steps_;
    auto next_if = [&](bool cond, int max_steps) {
      if (cond || phase_steps_ >= max_steps) ++phase_, phase_steps_ = 0;
    };
    switch (script_) {
      case Script::kPush: {
        const Matrix3d rot = FrameFromZY(-n, up, R.col(1));
        const double off = 0.10;
        if (phase_ == 0) {
          const Vector3d goal = handle + 0.12 * n;
          next_if((control_point(off) - goal).norm() < 0.03, 70);
          return EeAction(env, goal, rot, off, -1.0);
        }
        return EeAction(env, handle - 0.15 * n, rot, off, -1.0, 6.0);
      }
      case Script::kGraspPull: {
        // Fingers close across the bar: finger axis ⟂ bar and ⟂ approach.
        Vector3d y = n.cross(bar);
        if (y.norm() < 1e-6) y = up;
        const Matrix3d rot = FrameFromZY(-n, y, R.col(1));
        const double off = 0.085;  // pad centre
        if (phase_ == 0) {
          const Vector3d goal = handle + 0.15 * n;
          next_if((control_point(off) - goal).norm() < 0.02, 70);
          return EeAction(env, goal, rot, off, 1.0);
        }
        if (phase_ == 1) {
          next_if((control_point(off) - handle).norm() < 0.008, 50);
          return EeAction(env, handle, rot, off, 1.0, 5.0);
        }
        if (phase_ == 2) {
          next_if(false, 12);
          return EeAction(env, handle, rot, off, -1.0, 5.0);
        }
        return EeAction(env, handle + 0.2 * n, rot, off, -1.0, 2.0);
      }
      case Script::kHookPull: {
        // Hand points down, tilted 25° so the palm stays in front of the
        // panels above; the closed fingers slide into the gap behind the bar.
        const double tilt = 25.0 * 3.14159265358979 / 180.0;
        const Matrix3d rot = FrameFromZY(-std::cos(tilt) * up - std::sin(tilt) * n, bar, R.col(1));
        const double off = 0.10;  // fingertips
        const Vector3d gap = handle - (HandleHalfDepth(env) + 0.012) * n;
        const double ang = Eigen::AngleAxisd(rot * R.transpose()).angle();
        if (phase_ == 0) {  // up in front of the handle, turning the hand down
          const Vector3d goal = handle + 0.12 * n + 0.12 * up;
          next_if((control_point(off) - goal).norm() < 0.03 && ang < 0.15, 70);
          return EeAction(env, goal, rot, off, -1.0);
        }
        if (phase_ == 1) {  // over the gap behind the bar
          const Vector3d goal = gap + 0.12 * up;
          next_if((control_point(off) - goal).norm() < 0.01 && ang < 0.1, 60);
          return EeAction(env, goal, rot, off, -1.0);
        }
        if (phase_ == 2) {  // fingertips down into the gap
          const Vector3d goal = gap - 0.015 * up;
          next_if((control_point(off) - goal).norm() < 0.01, 40);
          return EeAction(env, goal, rot, off, -1.0, 4.0);
        }
        return EeAction(env, gap - 0.015 * up + 0.2 * n, rot, off, -1.0, 2.0);
      }
    }
    return std::vector<double>(env.action_dim(), 0.0);
  }

 private:
  Script script_;
  int phase_ = 0;
  int phase_steps_ = 0;
};

}  // namespace

std::unique_ptr<Controller> MakeRandomController(uint64_t seed, double scale) {
  return std::make_unique<RandomController>(seed, scale);
}
std::unique_ptr<Controller> MakeRamController(const Eigen::Vector3d& target, double gripper) {
  return std::make_unique<RamController>(target, gripper);
}
std::unique_ptr<Controller> MakeScriptedController(Script s) {
  return std::make_unique<ScriptedController>(s);
}
Script DefaultScript(Task t) { return IsCloseTask(t) ? Script::kPush : Script::kGraspPull; }

absl::StatusOr<Script> ParseScript(const std::string& name) {
  if (name == "push") return Script::kPush;
  if (name == "grasp_pull") return Script::kGraspPull;
  if (name == "hook_pull") return Script::kHookPull;
  return absl::InvalidArgumentError("script: must be push, grasp_pull or hook_pull; got '" + name + "'");
}

Eigen::Vector3d PartFrontNormal(const Env& env) {
  const Eigen::Matrix3d part_r = env.observation().part.rotation.toRotationMatrix();
  const Eigen::Matrix3d closed_r = env.object_in_world().linear() * env.object().joint_in_object.linear();
  const Eigen::Vector3d n_part = closed_r.transpose() * Eigen::Vector3d::UnitX();
  return (part_r * n_part).normalized();
}

Eigen::Vector3d HandleBarAxis(const Env& env) {
  const assets::TaskObject& obj = env.object();
  const Eigen::Vector3d h = obj.handle_in_part;
  const Eigen::Matrix3d part_r = env.observation().part.rotation.toRotationMatrix();
  for (const auto& b : obj.target.boxes) {
    const Eigen::Vector3d local = b.box_in_frame.inverse() * h;
    if ((local.cwiseAbs().array() <= b.half_extents_m.array() + 1e-6).all()) {
      int k = 0;
      for (int i = 1; i < 3; ++i)
        if (b.half_extents_m[i] > b.half_extents_m[k]) k = i;
      return part_r * b.box_in_frame.linear().col(k);
    }
  }
  return IsDoorTask(env.config().task.task) ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
}

}  // namespace e2eaff::sim
