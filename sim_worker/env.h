// One simulated environment: the Panda on its x/y base (assets/robot_model.h)
// in front of one task object, stepped by Simbody at a fixed physics step with
// the project's own collision (sim_worker/collision.h) and Hunt–Crossley
// contact, PD control at 60 Hz, the task's reward and success.
//
// Contract:
//  - Create() builds the Simbody system from the robot's URDF text (urdfdom)
//    and the TaskObject (shared, immutable), places robot and object
//    (PlacementConfig), and resets. Errors (bad URDF, empty object, invalid
//    config) come back as a Status; Simbody exceptions never escape.
//  - Step(action) applies one action (11-D in joint mode, 9-D in end-effector
//    mode; entries clipped to [−1, 1], NaN rejected), advances one control
//    step (PhysicsConfig::substeps semi-implicit Euler steps) and fills a
//    StepResult. Stepping after done returns FailedPrecondition until Reset().
//  - Deterministic: same object, config and seed → bit-identical results.
//  - Reset() restores every state variable (robot q/u, PD targets, previous
//    actions, target joint, step counter) to the start state, plus the seeded
//    initial-pose noise (method.md §12).
//  - Threading: an Env is used by one thread at a time; different Envs may be
//    stepped concurrently (they share only the immutable TaskObject/model).
//
// Frames: world z up; the object's front faces +x; the robot root faces −x.
// Poses are world-frame position + unit quaternion (w, x, y, z).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "assets/robot_model.h"
#include "assets/task_object.h"
#include "sim_worker/config.h"
#include "sim_worker/task.h"

namespace e2eaff::sim {

constexpr int kJointActionDim = 11;  // base x, base y, joints 1–7, finger 1, finger 2
constexpr int kEeActionDim = 9;      // base x, base y, v(3), w(3), gripper
constexpr int kStateDim = 49;        // dims 43–48 (MPO) are left 0 for the learner
constexpr int kStateFilledDims = 43;

struct Pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // w, x, y, z
  Eigen::Isometry3d ToIsometry() const;
  static Pose FromIsometry(const Eigen::Isometry3d& x);
};

enum class GripperPart : int { kHand = 0, kFinger1 = 1, kFinger2 = 2 };

// The gripper touched the target part during this control step.
struct ContactEvent {
  Eigen::Vector3d point_in_part = Eigen::Vector3d::Zero();  // target-part frame, m
  GripperPart part = GripperPart::kHand;
  double normal_force_n = 0.0;
};

struct Observation {
  // Robot state, method.md §4, dims 0–42 filled, 43–48 zero, clipped ±obs_clip.
  std::array<float, kStateDim> state{};
  Pose object, part, hand, hand_tip, finger1, finger2;
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();  // robot root, world
  double q = 0.0;      // target joint, normalised (0 = closed)
  double qdot = 0.0;
  std::array<double, 11> robot_q{};  // the 11 actuated DOFs, raw (rad / m)
};

struct StepResult {
  int step = 0;  // control steps since reset, 1 … episode_length
  Observation obs;
  double reward = 0.0;
  RewardTerms terms;
  bool success = false;          // criterion at this step
  bool episode_success = false;  // criterion held at some step of this episode
  bool done = false;             // step == episode_length
  bool timeout = false;          // done by the time limit (always, no early end)
  // Diagnostics (not inputs of learning): the hand tip within the task's
  // dist_threshold of the handle point; both finger commands closing (< 0)
  // with both fingers touching the target part during the step; |q − q
  // right after the reset| (rad or m).
  bool near_handle = false;
  bool grasped = false;
  double part_displacement = 0.0;
  // The episode this step belongs to began from a demonstration state
  // (ResetConfig::demo_start_share), at that episode step.
  bool episode_from_demo = false;
  int episode_start_step = 0;
  std::vector<ContactEvent> contacts;
  double max_penetration_m = 0.0;  // deepest robot–object overlap in this step
  int num_contacts = 0;            // contact pairs summed over the substeps
  // Set by Stepper with auto-reset when done: the first observation of the
  // next episode (the env has already been reset).
  std::optional<Observation> next_episode;
  // Set by Stepper with StepperOptions::record_link_poses: Env::LinkPoses()
  // after this step (before an auto-reset), for recording episodes.
  std::vector<Pose> link_poses;
};

// States of one scripted episode on an env's object (Env::FullState() before
// each step), the starts of ResetConfig::demo_start_share. Built by
// RecordScriptedDemo (sim_worker/demo_starts.h); immutable, shared by the
// replicas of an object.
struct DemoStarts {
  std::vector<std::vector<double>> states;  // states[t] = before step t + 1
  int first_success_step = -1;              // -1: the script did not succeed (no states)
};

class Env {
 public:
  static absl::StatusOr<std::unique_ptr<Env>> Create(
      std::shared_ptr<const assets::TaskObject> object, const EnvConfig& config,
      uint64_t seed);
  ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const Observation& Reset();               // next seed from the env's RNG stream
  const Observation& Reset(uint64_t seed);  // reseed, then reset
  absl::Status Step(const double* action, int size, StepResult* out);
  absl::Status Step(const std::vector<double>& action, StepResult* out) {
    return Step(action.data(), static_cast<int>(action.size()), out);
  }

  const Observation& observation() const;
  int step_count() const;
  // Starts the running episode's step counter at `step` (0 <= step <
  // episode_length, else InvalidArgument): the episode then ends after
  // episode_length - step more steps (ResetConfig::stagger_first_episode).
  absl::Status SetStepCount(int step);
  const EnvConfig& config() const;
  const assets::TaskObject& object() const;
  const assets::RobotModel& robot() const;
  int action_dim() const;
  Eigen::Isometry3d object_in_world() const;
  Eigen::Isometry3d root_in_world() const;
  Eigen::Vector3d handle_in_world() const;  // at the current q
  // Max point (method.md §7) in the target part's frame; enables the MPR term.
  void SetMaxPoint(std::optional<Eigen::Vector3d> mp_in_part);

  // Every state variable (q, u, PD targets, finger efforts, previous actions,
  // step, episode flag) as one vector, for tests of Reset and determinism.
  std::vector<double> FullState() const;
  // The inverse of FullState() on an env of the same object and config
  // (InvalidArgument when the length or a value is not one it could hold).
  absl::Status RestoreFullState(const std::vector<double>& full_state);
  // With demo starts set and ResetConfig::demo_start_share > 0, each reset
  // draws (from the env's seeded stream, always two numbers, so the stream
  // does not depend on the demo) whether to begin from states[t], t uniform
  // over [0, min(first success + demo_tail_steps + 1, states.size())) (its
  // last demo_window_steps when that is > 0); the
  // episode then runs episode_length steps from there (the step counter
  // starts at 0; StepResult::episode_start_step says t). Null or empty:
  // every reset is the method's.
  void SetDemoStarts(std::shared_ptr<const DemoStarts> demo);
  bool episode_from_demo() const;
  // Test hooks: set the 11 robot positions (targets follow) or the target
  // joint; velocities are zeroed. Observation is refreshed.
  absl::Status SetRobotPositions(const std::array<double, 11>& q);
  absl::Status SetTargetJoint(double q, double qdot);
  // Wall time spent since Create in physics substeps and in per-step
  // outputs (observation, reward, contacts), seconds; for benchmarks.
  struct Timing { double physics_s = 0, outputs_s = 0; long steps = 0; };
  const Timing& timing() const;
  // World pose of every robot link (RobotModel::links order), for rendering.
  std::vector<Pose> LinkPoses() const;
  // Current PD targets of the 9 controlled DOFs.
  std::array<double, 9> pd_targets() const;

 // Implementation detail (public only so that the Simbody force element in
  // env.cc can name it).
  struct Impl;

 private:
  Env();
  std::unique_ptr<Impl> impl_;
};

}  // namespace e2eaff::sim
