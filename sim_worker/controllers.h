// Controllers that produce actions for an Env without a learner: a seeded
// random controller (either mode) and scripted end-effector controllers
// (push, grasp-and-pull, hook-and-pull) that drive the hand through the
// Env's end-effector mode (differential IK) from the task object's geometry
// (handle point, bar axis, the gap behind the bar from the target's boxes).
// The grasp opens drawers and doors (pulling along the hinge arc), the hook
// drawers; measured success per subcategory: docs/PERFORMANCE_sim.md
// "Known limitations" (bench/sim/script_sweep).
//
// Contract: Act() reads only the Env's public observation and object data and
// returns an action of env.action_dim() entries in [−1, 1]. Scripted
// controllers require ControlMode::kEndEffector (Act returns zeros otherwise).
// A controller is used by one thread at a time; Reset() before each episode.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sim_worker/env.h"

namespace e2eaff::sim {

class Controller {
 public:
  virtual ~Controller() = default;
  virtual void Reset() {}
  virtual std::vector<double> Act(const Env& env) = 0;
  // Scripted controllers: index of the current phase (0 = approach); for
  // traces and tests. Others: 0.
  virtual int phase() const { return 0; }
};

// kGraspPullFeedback: the grasp-and-pull with its phase read from the state
// at every step (no memory): the labeller for behaviour cloning and DAgger.
enum class Script { kPush, kGraspPull, kHookPull, kGraspPullFeedback };

// Uniform actions in [−scale, scale], seeded (same seed → same actions).
std::unique_ptr<Controller> MakeRandomController(uint64_t seed, double scale = 1.0);
// Maximum-speed hand motion toward a fixed world point (for pass-through tests).
std::unique_ptr<Controller> MakeRamController(const Eigen::Vector3d& target_world,
                                              double gripper);
std::unique_ptr<Controller> MakeScriptedController(Script script);
// push for the close tasks, grasp-and-pull for the open tasks.
Script DefaultScript(Task task);
absl::StatusOr<Script> ParseScript(const std::string& name);

// Outward normal of the target part's front face (world) at the current q.
Eigen::Vector3d PartFrontNormal(const Env& env);
// Long axis of the handle bar (world), from the target box containing the
// handle point; falls back to world z for doors and world y for drawers.
Eigen::Vector3d HandleBarAxis(const Env& env);

}  // namespace e2eaff::sim
