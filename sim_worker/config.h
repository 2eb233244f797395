// Configuration of one simulated environment (task, control, physics,
// placement, reset, contact recording). Every number of method.md §2, §3, §5,
// §11, §12 is a field here with the method's value as default.
//
// Contract: FromJson() accepts a JSON object whose keys are the field names
// below (nested sections "task", "control", "physics", "placement", "reset",
// "contacts"), rejects unknown keys and out-of-range values with a message
// naming the field path (e.g. "env.physics.substeps: must be in [1, 1000]"),
// and starts from the method's defaults for the given task. Plain data,
// copyable, thread-compatible. Units: SI (m, rad, s, N, N·m, kg).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace e2eaff::sim {

enum class Task { kCloseDoor, kOpenDoor, kPushDrawer, kPullDrawer };
enum class ControlMode { kJoint, kEndEffector };

absl::StatusOr<Task> ParseTask(const std::string& name);
const char* TaskName(Task task);
bool IsDoorTask(Task task);   // revolute target joint
bool IsCloseTask(Task task);  // success = |q − q_lower| < tolerance

struct TaskConfig {
  Task task = Task::kCloseDoor;
  int episode_length = 192;           // control steps, no early termination
  double start_q = 0.3;               // rad or m (0 = closed)
  double success_tolerance = 0.01;    // close tasks: |q − q_lower| < tol
  double success_threshold = 0.09;    // open tasks: q > thr
  double spring_stiffness = 30.0;     // toward start_q, N·m/rad or N/m
  double spring_cap = 4.0;            // |spring force| ≤ cap
  double joint_friction = 2.0;        // Coulomb, N·m or N
  double joint_friction_smoothing = 0.01;  // rad/s or m/s (raised for stability)
  // Reward (method.md §5).
  double dist_threshold = 0.1;        // dist doubled when d ≤ thr
  double rot_weight = 0.5;
  double q_weight = -10.0;            // −10 close, +10 open door, +20 pull drawer
  double reward_offset = 0.0;         // −0.75 for the open tasks
  double grip_weight = 0.0;           // open door: 0.1·(−(a_f1 + a_f2))
  double mpr_weight = 0.1;            // 0.1 close door, 0.01 others
  double mpr_threshold = 0.1;
  bool stage_flag = false;            // state dim 42 (off: quirk §12)
  // Reward shaping beyond the method (docs/TRAINING.md "Opening tasks"):
  // "paper" = method.md §5 as is; "grasp_gated" (open tasks) = the peers'
  // grasp-gated opening reward: q_term × (1 + grasped), + grasp_bonus while
  // grasped, and the grip term paid for open fingers while the hand tip is
  // farther than dist_threshold from the handle (closed ones within it);
  // "held" (open tasks) = the same, except that the q term is paid only while
  // grasped (q_term × 2 while held, 0 otherwise): a part pushed or dragged
  // open without a grasp earns nothing for its opening.
  std::string shaping = "paper";
  double grasp_bonus = 0.5;
  // The script the scripted warm start runs (learner.variant.
  // warm_start_iterations; sim_worker/controllers.h): "default" = the task's
  // (push for the close tasks, grasp_pull for the open ones), or
  // push | grasp_pull | grasp_pull_feedback | hook_pull.
  std::string warm_start_script = "default";

  static TaskConfig Defaults(Task task);
  // `j` must hold "task" (a name); other keys override that task's defaults.
  static absl::StatusOr<TaskConfig> FromJson(const nlohmann::json& j,
                                             const std::string& path = "task");
};

struct ControlConfig {
  ControlMode mode = ControlMode::kJoint;
  double control_dt_s = 1.0 / 60.0;
  double action_scale = 20.0;        // target += a · dt · scale
  double pd_stiffness = 400.0;
  double pd_damping = 40.0;
  bool clamp_pd_to_effort = true;    // PD force limited by the URDF effort
  double finger_effort_n = 20.0;     // finger force = a · this
  // End-effector mode: action = [base x, base y, vx, vy, vz, wx, wy, wz,
  // gripper] in [−1, 1]; hand-tip twist = a · max speed (world frame).
  double ee_max_linear_mps = 1.0;
  double ee_max_angular_rps = 2.0;
  double ik_damping = 0.05;          // damped least squares λ
  double ee_max_target_lead = 0.3;   // |PD target − q| ≤ this per arm joint (anti-windup), rad
  // End-effector mode, beyond the method: the gripper value's sign alone
  // commands the fingers (< 0 closes with finger_effort_n, ≥ 0 opens), as
  // the peers' binary grippers; false = force proportional to the value.
  bool binary_gripper = false;
  // End-effector mode, beyond the method: > 0 moves the base PD targets at
  // a · this (m/s) instead of a · action_scale (the joint mode's 20 per s,
  // i.e. 0.33 m per step per unit action, which makes the base's
  // exploration noise alone break a held grasp: bench/sim/grasp_hold).
  double ee_base_speed_mps = 0.0;
  double velocity_obs_scale = 1.0;   // state dims 9–17 multiply velocities by this
  double obs_clip = 5.0;
};

struct PhysicsConfig {
  int substeps = 13;                     // physics steps per control step (h ≈ 1.28 ms; docs/PERFORMANCE_sim.md)
  double contact_stiffness = 3e6;        // Hunt–Crossley k, N/m^1.5
  double contact_dissipation = 0.5;      // Hunt–Crossley c, s/m
  double friction = 0.5;                 // Coulomb μ
  double friction_smoothing_mps = 0.01;  // regularisation velocity (raised per step)
  // Friction of gripper (hand, finger) contacts on the target part:
  // "regularized" = Coulomb smoothed over max(friction_smoothing_mps,
  // μ·fn·h/m_eff), which a light finger's stability bound makes a wide
  // viscous band (a held grasp creeps: bench/sim/grasp_hold); "anchored" =
  // stick–slip: a tangential spring–damper to the point where the contact
  // began, slipping (its anchor dragged) once it would pass μ·fn, so a
  // grasp holds statically. Other contacts stay regularized.
  std::string friction_model = "regularized";
  double mesh_thickness_m = 0.01;        // triangle soups collide as slabs this thick
  double arm_stop_stiffness = 5e4;       // joint-limit stops, N·m/rad
  double arm_stop_damping = 50.0;
  double finger_stop_stiffness = 2e4;    // N/m
  double finger_stop_damping = 40.0;
  double base_stop_stiffness = 3e5;      // N/m
  double base_stop_damping = 2000.0;
  double part_stop_stiffness = 1e5;      // target joint limits
  double part_stop_damping = 200.0;
  // Every limit-stop stiffness is capped at (stop_max_omega_h / h)^2 times the
  // joint's inertia (mass), so no stop's natural frequency ω satisfies ω·h >
  // this value: explicit Euler diverges at ω·h = 2, and a light door's hinge
  // stop at 1e5 N·m/rad would (docs/PERFORMANCE_sim.md "Step size").
  double stop_max_omega_h = 0.8;
  // The same bound for contact: beyond the depth where Hunt–Crossley's
  // tangent stiffness would exceed (contact_max_omega_h / h)^2 times the
  // pair's reduced mass, the normal force grows linearly with that stiffness.
  double contact_max_omega_h = 1.0;
  bool robot_gravity = false;            // method: gravity off for the robot
  bool part_gravity = true;              // gravity on the target part
  double gravity_mps2 = 9.81;
  double part_density_kgpm3 = 500.0;     // target part mass from its boxes
  double part_min_mass_kg = 0.5;
  bool arm_links_collide = true;         // links 0–7 collide (hand/fingers always)
  std::string collision_source = "auto"; // auto | boxes | meshes
};

struct PlacementConfig {
  // The object's front face (max x of its bounds) at x = 0, bottom at z = 0,
  // centred in y. The robot root faces −x; it stands `reach_m` in front of the
  // handle (or part centre) at the start q, `handle_height_m` below it and at
  // its lateral position, plus `offset` (method.md §3: "within comfortable
  // reach for every object").
  double reach_m = 0.6;
  double handle_height_m = 0.45;
  double offset_x_m = 0.0, offset_y_m = 0.0, offset_z_m = 0.0;
};

struct ResetConfig {
  double pose_noise = 0.02;  // uniform ± on each of the 9 DOFs (rad or m), seeded
  double finger_noise_m = 0.0;
  // Demonstration starts (beyond the method; 0 = the method's resets): the
  // share of episodes that begin from a state of the scripted controller's
  // successful episode on the same object (sim_worker/demo_starts.h), drawn
  // uniformly over its steps up to demo_tail_steps past its first success,
  // in the style of reference-state initialisation; such an episode lasts
  // episode_length steps from that state. Needs end-effector
  // control (the scripts drive the hand).
  double demo_start_share = 0.0;
  int demo_tail_steps = 24;
  // > 0: draw only from the last demo_window_steps of that range (the
  // grasp-and-pull end of the demonstration); 0 = the whole range.
  int demo_window_steps = 0;
  // The first episode after an assignment of each environment starts at a
  // seeded uniform step in [0, episode_length) (so it is shorter): the
  // environments then no longer all reset together, and each iteration's
  // batch holds every phase of an episode instead of the same 16 steps of
  // all of them (beyond the method; the behaviour-cloning warm start fits
  // one phase per iteration and forgets the others without it).
  bool stagger_first_episode = false;
};

struct ContactConfig {
  bool only_while_moving = false;      // record only when |qdot| > threshold
  double moving_qdot_threshold = 1e-3;
};

struct EnvConfig {
  TaskConfig task;
  ControlConfig control;
  PhysicsConfig physics;
  PlacementConfig placement;
  ResetConfig reset;
  ContactConfig contacts;

  static EnvConfig Defaults(Task task);
  // Requires "task": {"task": "<name>", ...}; other sections optional.
  static absl::StatusOr<EnvConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
};

}  // namespace e2eaff::sim
