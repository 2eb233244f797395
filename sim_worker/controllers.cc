#include "sim_worker/controllers.h"

#include <algorithm>
#include <cmath>
#include <limits>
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

// One end-effector command: move the control point (hand origin + offset·z)
// to `point` with hand rotation `rot`.
struct EeGoal {
  Vector3d point = Vector3d::Zero();
  Matrix3d rot = Matrix3d::Identity();
  double offset = 0.1;
  double gripper = -1.0;
  double gain = 4.0;       // 1/s on the position error
  double max_speed = 1.0;  // fraction of ee_max_linear_mps
  // Base: kElbow regulates the elbow and the lateral offset (see EeAction);
  // kTipError follows the tip error (1.5/s), which buys reach for goals
  // behind a panel (push); kHold keeps the base target.
  enum class Base { kElbow, kTipError, kHold } base = Base::kElbow;
  double elbow_pref = -0.3;  // normalised joint 4 (−1 fully bent, +1 straight)
  double elbow_gain = 0.4;   // base m/s per unit of elbow error
  double base_max_mps = 0.15;
  // World y the base centres on (kElbow); NaN: the goal point's y.
  double base_y = std::numeric_limits<double>::quiet_NaN();
};

// World position of the base carriage (the arm's link 0 footprint): the
// root frame faces −x, so world = root − (q_base_x, q_base_y).
Vector3d BaseInWorld(const Observation& o) {
  return o.root_position - Vector3d(o.robot_q[0], o.robot_q[1], 0.0);
}

// Builds an EE action that moves the control point toward the goal,
// saturating at goal.max_speed. The error is taken from the pose predicted
// `lead_s` ahead from the hand's velocity (the PD-tracked targets lag the
// commands by about kd/kp = 0.1 s).
//
// Base (move_base): the arm alone cannot reach every goal with the hand
// horizontal or pointing down from the fixed placement (method.md §3 puts
// the handle 0.6 m in front of the root), and a base that chases the tip
// error drives the arm into its elbow / wrist limits when the tip is held
// up. Instead the base regulates the elbow: joint 4 (normalised in the
// state) is kept near `elbow_pref` by moving the base along world x (bent →
// back away, stretched → come closer), and the goal's lateral offset from
// the base is reduced along world y (joint 1 stays near its middle). Both
// are slow (≤ base_max_mps) so that the lag of the heavy base, which the
// IK's base compensation does not see, stays small.
std::vector<double> EeAction(const Env& env, const EeGoal& g) {
  if (env.config().control.mode != ControlMode::kEndEffector) return std::vector<double>(env.action_dim(), 0.0);
  std::vector<double> a(kEeActionDim, 0.0);
  const Observation& o = env.observation();
  const double lead_s = 0.1;
  const double tip_off = env.robot().hand_tip_offset_m;
  const Vector3d tip_des = g.point + (tip_off - g.offset) * g.rot.col(2);
  const ControlConfig& c = env.config().control;
  const Vector3d v_hand(o.state[27], o.state[28], o.state[29]);
  const Vector3d w_hand(o.state[30], o.state[31], o.state[32]);
  const Vector3d e = tip_des - (o.hand_tip.position + lead_s * v_hand);
  Vector3d v = g.gain * e / c.ee_max_linear_mps;
  if (v.norm() > g.max_speed) v *= g.max_speed / v.norm();
  const Matrix3d R = o.hand.rotation.toRotationMatrix();
  const Eigen::AngleAxisd err(g.rot * R.transpose());
  Vector3d w = (6.0 * err.angle() * err.axis() - 0.6 * w_hand) / c.ee_max_angular_rps;
  if (w.norm() > 1.0) w /= w.norm();
  for (int k = 0; k < 3; ++k) a[2 + k] = v[k], a[5 + k] = w[k];
  const double per_action = c.control_dt_s * c.action_scale;  // m of target per unit action
  if (g.base == EeGoal::Base::kTipError) {
    // The root frame faces −x: root x = −world x, root y = −world y.
    const Vector3d e_tip = tip_des - o.hand_tip.position;
    a[0] = std::clamp(-1.5 * e_tip.x() * c.control_dt_s / per_action, -1.0, 1.0);
    a[1] = std::clamp(-1.5 * e_tip.y() * c.control_dt_s / per_action, -1.0, 1.0);
  } else if (g.base == EeGoal::Base::kElbow) {
    const double elbow_pref = g.elbow_pref, k_elbow = g.elbow_gain;
    const double k_lat = 1.0, vmax = g.base_max_mps;
    const double vx = std::clamp(k_elbow * (elbow_pref - static_cast<double>(o.state[5])), -vmax, vmax);
    const double ref_y = std::isnan(g.base_y) ? g.point.y() : g.base_y;
    const double vy = std::clamp(k_lat * (ref_y - BaseInWorld(o).y()), -vmax, vmax);
    a[0] = std::clamp(-vx * c.control_dt_s / per_action, -1.0, 1.0);
    a[1] = std::clamp(-vy * c.control_dt_s / per_action, -1.0, 1.0);
  }
  a[8] = g.gripper;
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
    EeGoal g;
    g.point = target_;
    g.rot = R;
    g.offset = env.robot().hand_tip_offset_m;
    g.gripper = gripper_;
    g.gain = 1e3;
    g.base = EeGoal::Base::kHold;
    return EeAction(env, g);
  }

 private:
  Vector3d target_;
  double gripper_;
};

// Geometry of the handle in the target part's frame (closed pose), from the
// target's collision boxes: the bar's half thickness along the front normal
// and the distance from the bar's centre back to the panel face behind it
// (the first target box a ray from the handle along −normal enters, the
// bar's own box and the standoffs beside the handle point excluded).
struct HandleGeometry {
  double half_depth = 0.01;  // bar half thickness along n, m
  double face_depth = 0.045; // handle centre → panel face behind it, m
  double gap() const { return face_depth - half_depth; }
};

HandleGeometry MeasureHandle(const Env& env) {
  const assets::TaskObject& obj = env.object();
  const Matrix3d closed_r = env.object_in_world().linear() * obj.joint_in_object.linear();
  const Vector3d n_part = closed_r.transpose() * Vector3d::UnitX();
  const Vector3d h = env.observation().part.ToIsometry().inverse() * env.handle_in_world();
  HandleGeometry g;
  bool have_bar = false;
  double t_face = 1e9;
  for (const auto& b : obj.target.boxes) {
    const Vector3d local = b.box_in_frame.inverse() * h;
    const Vector3d n_box = b.box_in_frame.linear().transpose() * n_part;
    if ((local.cwiseAbs().array() <= b.half_extents_m.array() + 1e-6).all()) {
      g.half_depth = n_box.cwiseAbs().dot(b.half_extents_m);
      have_bar = true;
      continue;
    }
    // Slab test of the ray local − t·n_box, t > 0.
    double t0 = 0.0, t1 = 1.0;
    bool hit = true;
    for (int k = 0; k < 3 && hit; ++k) {
      const double d = -n_box[k];
      if (std::abs(d) < 1e-9) {
        hit = std::abs(local[k]) <= b.half_extents_m[k];
        continue;
      }
      double ta = (-b.half_extents_m[k] - local[k]) / d, tb = (b.half_extents_m[k] - local[k]) / d;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      hit = t0 <= t1;
    }
    if (hit) t_face = std::min(t_face, t0);
  }
  if (!have_bar) g.half_depth = 0.01;
  if (t_face < 0.5 && t_face > g.half_depth + 0.005) g.face_depth = t_face;
  else g.face_depth = g.half_depth + 0.035;
  return g;
}

// Handle position (world) at target-joint position q.
Vector3d HandleAt(const Env& env, double q) {
  const Eigen::Isometry3d part = env.observation().part.ToIsometry();
  const Vector3d h_part = part.inverse() * env.handle_in_world();
  return env.object_in_world() * env.object().PartInObject(q) * h_part;
}

// The grasp-and-pull's hand frame, pad offset and base behaviour at the
// handle (shared by the phased script and the state-feedback one); writes
// the horizontal approach direction.
EeGoal GraspGoalAt(const Env& env, const Vector3d& handle, const Vector3d& n, const Vector3d& bar, const Matrix3d& R,
                 Vector3d* approach_out) {
  const bool door = env.object().joint_kind == assets::JointKind::kRevolute;
  const Vector3d up = Vector3d::UnitZ();
  EeGoal g;
  // Fingers close across the bar: finger axis ⟂ bar and ⟂ approach.
  // The approach is pitched down (45° at drawers, 20° at doors): with
  // a horizontal hand at the handle height (0.45 m above the root,
  // about shoulder height) joint 6 runs into its upper limit; at doors
  // less pitch keeps the pads on the vertical bar's sides. At doors the
  // approach is also yawed 45° toward the free edge: the pads then
  // close diagonally across the bar, so that the pull along the arc
  // presses the far pad against the bar's back (normal force) instead
  // of relying on pad friction alone (2 × 20 N × μ 0.5 = 20 N, less
  // than a narrow door's 4–6 N·m of spring + friction needs). The base
  // centres on the handle, not on the off-side pre-grasp point.
  // Measured (bench/sim/script_sweep): drawers best at 45° pitch,
  // doors at 15–30° pitch and −40…−50° yaw.
  const double pitch = (door ? 20.0 : 45.0) * 3.14159265358979 / 180.0;
  Vector3d approach = n;  // the horizontal direction the hand comes from
  if (door) {
    const Vector3d hinge = env.object_in_world() * env.object().joint_in_object.translation();
    Vector3d u = hinge - handle;
    u -= u.dot(n) * n + u.dot(bar) * bar;
    const double yaw = -45.0 * 3.14159265358979 / 180.0;
    if (u.norm() > 1e-6) approach = std::cos(yaw) * n + std::sin(yaw) * u.normalized();
  }
  const Vector3d z = -std::cos(pitch) * approach - std::sin(pitch) * up;
  Vector3d y = z.cross(bar);
  if (y.norm() < 1e-6) y = up;
  g.rot = FrameFromZY(z, y, R.col(1));
  g.elbow_pref = -0.5;
  g.elbow_gain = 1.0;
  g.base_max_mps = 0.3;
  g.offset = 0.085;  // pad centre
  g.base_y = handle.y();
  *approach_out = approach;
  return g;
}

class ScriptedController : public Controller {
 public:
  explicit ScriptedController(Script s) : script_(s) {}
  void Reset() override { phase_ = 0; phase_steps_ = 0; stuck_ = 0; best_ = 1e9; have_geom_ = false; }
  int phase() const override { return phase_; }
  std::vector<double> Act(const Env& env) override {
    const Observation& o = env.observation();
    if (!have_geom_) geom_ = MeasureHandle(env), have_geom_ = true;
    const bool door = env.object().joint_kind == assets::JointKind::kRevolute;
    const Vector3d n = PartFrontNormal(env);
    const Vector3d handle = env.handle_in_world();
    const Vector3d up = Vector3d::UnitZ();
    const Vector3d bar = HandleBarAxis(env);
    const Matrix3d R = o.hand.rotation.toRotationMatrix();
    auto control_point = [&](double off) {
      return Vector3d(o.hand.position + off * R.col(2));
    };
    ++phase_steps_;
    auto next = [&]() { ++phase_, phase_steps_ = 0, stuck_ = 0, best_ = 1e9; };
    auto next_if = [&](bool cond, int max_steps) {
      if (cond || phase_steps_ >= max_steps) next();
    };
    // Pull target: the handle further along its own path (a line for
    // drawers, the hinge arc for doors), so that the goal moves with the
    // part. The pull ends at pull_to (0.2 m / 0.6 rad: well past the success
    // threshold, short of the open limit; pulling against a stop only drags
    // the fingers off the handle).
    const double pull_step = door ? 0.6 : 0.15;
    const double pull_to = std::min(door ? 0.6 : 0.2, env.object().q_open_limit);
    const double q_pull = std::max(o.q, std::min(o.q + pull_step, pull_to));
    EeGoal g;
    switch (script_) {
      case Script::kPush: {
        g.rot = FrameFromZY(-n, up, R.col(1));
        g.offset = 0.10;
        g.gripper = -1.0;
        g.base = EeGoal::Base::kTipError;
        if (phase_ == 0) {
          g.point = handle + 0.12 * n;
          next_if((control_point(g.offset) - g.point).norm() < 0.03, 70);
          return EeAction(env, g);
        }
        g.point = handle - 0.15 * n;
        g.gain = 6.0;
        return EeAction(env, g);
      }
      case Script::kGraspPull: {
        Vector3d approach;
        g = GraspGoalAt(env, handle, n, bar, R, &approach);
        const double ang = Eigen::AngleAxisd(g.rot * R.transpose()).angle();
        if (phase_ == 0) {  // in front of the handle, fingers open
          g.point = handle + 0.15 * approach;
          g.gripper = 1.0;
          next_if((control_point(g.offset) - g.point).norm() < 0.03 && ang < 0.15, 70);
          return EeAction(env, g);
        }
        if (phase_ == 1) {  // straight in along −approach
          g.point = handle;
          g.gripper = 1.0;
          g.gain = 6.0;
          g.max_speed = 0.4;
          // Close once the pads straddle the bar: depth and closing-axis
          // errors small; along the bar the pads may sit off-centre.
          const Vector3d e = control_point(g.offset) - handle;
          next_if(std::abs(e.dot(n)) < 0.006 && std::abs(e.dot(g.rot.col(1))) < 0.008 &&
                      std::abs(e.dot(bar)) < 0.02, 45);
          return EeAction(env, g);
        }
        g.gripper = -1.0;
        if (phase_ == 2) {  // close on the bar
          g.point = handle;
          g.gain = 5.0;
          next_if(false, 12);
          return EeAction(env, g);
        }
        g.point = HandleAt(env, q_pull);
        g.gain = 2.0;
        return EeAction(env, g);
      }
      case Script::kGraspPullFeedback:  // made by MakeScriptedController as its own class
        break;
      case Script::kHookPull: {
        // Hand points down, tilted 30° so the palm and wrist stay in front
        // of the panels (and other handles) above; the closed fingertips
        // slide into the gap behind the bar, next to the panel face (where
        // the gap is widest for a finger leaning toward the bar). The hand
        // comes over the slot low (5 cm above the bar centre) and slowly:
        // an overshoot toward the cabinet at the old 12 cm height put the
        // fingers onto the cabinet's top panel when the drawer is the top one.
        // At a door (vertical bar, the gap closed above and below by the
        // standoffs) the hook comes in sideways: `entry` points from the slot
        // to where the fingertips come from (up at a drawer; at a door along
        // the panel toward the hinge). Not reliable at doors: the sideways
        // hand tracks poorly and seldom reaches the slot (see
        // docs/PERFORMANCE_sim.md); use the grasp there.
        Vector3d entry = up;
        if (door) {
          const Vector3d hinge = env.object_in_world() * env.object().joint_in_object.translation();
          Vector3d u = hinge - handle;
          u -= u.dot(n) * n + u.dot(bar) * bar;
          entry = u.norm() > 1e-6 ? Vector3d(u.normalized()) : Vector3d(n.cross(bar).normalized());
        }
        const double tilt = 30.0 * 3.14159265358979 / 180.0;
        g.rot = FrameFromZY(-std::cos(tilt) * entry - std::sin(tilt) * n, bar, R.col(1));
        g.offset = 0.098;  // centre of the fingertip capsules' lower ends
        g.elbow_pref = -0.3;
        g.gripper = -1.0;
        const double r_finger = 0.01;
        const double back = std::min(geom_.face_depth - r_finger - 0.003,
                                     geom_.half_depth + 0.5 * geom_.gap() + 0.004);
        const Vector3d slot = handle - back * n;
        const Vector3d cp = control_point(g.offset);
        const double ang = Eigen::AngleAxisd(g.rot * R.transpose()).angle();
        if (phase_ == 0) {  // in front of the handle, turning the hand
          g.point = handle + 0.10 * n + 0.05 * entry;
          next_if((cp - g.point).norm() < 0.03 && ang < 0.15, 60);
          return EeAction(env, g);
        }
        if (phase_ == 1) {  // over the slot, approached slowly (no overshoot over the top)
          g.point = slot + 0.05 * entry;
          g.max_speed = 0.35;
          const Vector3d e = cp - g.point;
          next_if(std::abs(e.dot(n)) < 0.007 && e.norm() < 0.02 && ang < 0.12, 50);
          return EeAction(env, g);
        }
        if (phase_ == 2) {  // fingertips into the slot
          g.point = slot - 0.005 * entry;
          g.max_speed = 0.2;
          g.base = EeGoal::Base::kHold;
          const double z = (cp - handle).dot(entry);
          if (z < best_ - 0.002) best_ = z, stuck_ = 0;
          else ++stuck_;
          next_if(z < 0.002 || stuck_ > 10, 35);
          return EeAction(env, g);
        }
        g.point = slot - 0.005 * entry + (HandleAt(env, q_pull) - handle);
        g.gain = 2.0;
        return EeAction(env, g);
      }
    }
    return std::vector<double>(env.action_dim(), 0.0);
  }

 private:
  Script script_;
  int phase_ = 0;
  int phase_steps_ = 0;
  int stuck_ = 0;
  double best_ = 1e9;
  bool have_geom_ = false;
  HandleGeometry geom_;
};

// Grasp-and-pull as state feedback (Script::kGraspPullFeedback): the
// phased script's goals, but the phase is read from the state at every step
// instead of being remembered, so that its action is a function of what a
// policy observes (behaviour-cloning labels on any state, DAgger). Rules, in
// order (e = pad centre − handle, w = finger opening, b = the bar's width
// across the fingers):
//   closed on the bar (w ≤ b + 6 mm) and |e| < 3 cm  → pull along the path;
//   pads straddle the bar (depth < 1 cm, across < 1.2 cm, along < 2 cm) or
//   fingers already closing (w < open − 5 mm) with |e| < 2 cm  → close;
//   near the approach line (lateral < 4 cm, 1 cm behind to 20 cm in front,
//   hand turned within 0.25 rad)  → go in with open fingers (a narrower
//   corridor chatters: going in drifts sideways by 2–4 cm before the
//   handle's pull corrects it);
//   otherwise  → the pre-grasp point 15 cm in front, fingers open.
class FeedbackGraspPull : public Controller {
 public:
  std::vector<double> Act(const Env& env) override {
    const Observation& o = env.observation();
    const bool door = env.object().joint_kind == assets::JointKind::kRevolute;
    const Vector3d n = PartFrontNormal(env);
    const Vector3d handle = env.handle_in_world();
    const Vector3d bar = HandleBarAxis(env);
    const Matrix3d R = o.hand.rotation.toRotationMatrix();
    Vector3d approach;
    EeGoal g = GraspGoalAt(env, handle, n, bar, R, &approach);
    const Vector3d e = o.hand.position + g.offset * R.col(2) - handle;
    const double ang = Eigen::AngleAxisd(g.rot * R.transpose()).angle();
    const double opening = o.robot_q[9] + o.robot_q[10];
    const double bar_width = BarWidthAlong(env, g.rot.col(1));
    const double pull_to = std::min(door ? 0.6 : 0.2, env.object().q_open_limit);
    const double q_pull = std::max(o.q, std::min(o.q + (door ? 0.6 : 0.15), pull_to));
    phase_ = 0;
    if (opening <= bar_width + 0.006 && e.norm() < 0.03) {
      phase_ = 3;
      g.point = HandleAt(env, q_pull);
      g.gripper = -1.0;
      g.gain = 2.0;
      return EeAction(env, g);
    }
    const bool straddle = std::abs(e.dot(n)) < 0.01 && std::abs(e.dot(g.rot.col(1))) < 0.012 &&
                          std::abs(e.dot(bar)) < 0.02;
    if (straddle || (opening < kOpen - 0.005 && e.norm() < 0.02)) {
      phase_ = 2;
      g.point = handle;
      g.gripper = -1.0;
      g.gain = 5.0;
      return EeAction(env, g);
    }
    const double depth = e.dot(approach);
    const double lateral = (e - depth * approach).norm();
    g.gripper = 1.0;
    if (lateral < 0.04 && depth > -0.01 && depth < 0.2 && ang < 0.25) {
      phase_ = 1;
      g.point = handle;
      g.gain = 6.0;
      g.max_speed = 0.4;
      return EeAction(env, g);
    }
    g.point = handle + 0.15 * approach;
    return EeAction(env, g);
  }
  int phase() const override { return phase_; }

 private:
  static constexpr double kOpen = 0.08;  // both fingers fully open, m
  // Width of the handle bar's box across direction y (world), m; 2 cm when
  // the handle point is in no box.
  static double BarWidthAlong(const Env& env, const Vector3d& y) {
    const assets::TaskObject& obj = env.object();
    const Eigen::Isometry3d part = env.observation().part.ToIsometry();
    const Vector3d y_part = part.linear().transpose() * y;
    for (const auto& b : obj.target.boxes) {
      const Vector3d local = b.box_in_frame.inverse() * obj.handle_in_part;
      if ((local.cwiseAbs().array() <= b.half_extents_m.array() + 1e-6).all())
        return 2.0 * (b.box_in_frame.linear().transpose() * y_part).cwiseAbs().dot(b.half_extents_m);
    }
    return 0.02;
  }
  int phase_ = 0;
};

}  // namespace

std::unique_ptr<Controller> MakeRandomController(uint64_t seed, double scale) {
  return std::make_unique<RandomController>(seed, scale);
}
std::unique_ptr<Controller> MakeRamController(const Eigen::Vector3d& target, double gripper) {
  return std::make_unique<RamController>(target, gripper);
}
std::unique_ptr<Controller> MakeScriptedController(Script s) {
  if (s == Script::kGraspPullFeedback) return std::make_unique<FeedbackGraspPull>();
  return std::make_unique<ScriptedController>(s);
}
Script DefaultScript(Task t) { return IsCloseTask(t) ? Script::kPush : Script::kGraspPull; }

absl::StatusOr<Script> ParseScript(const std::string& name) {
  if (name == "push") return Script::kPush;
  if (name == "grasp_pull") return Script::kGraspPull;
  if (name == "hook_pull") return Script::kHookPull;
  if (name == "grasp_pull_feedback") return Script::kGraspPullFeedback;
  return absl::InvalidArgumentError("script: must be push, grasp_pull, grasp_pull_feedback or hook_pull; got '" +
                                    name + "'");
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
