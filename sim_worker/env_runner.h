// What the worker's network loop needs from the simulator: build the
// environments of an assignment, reset them, step a subset of them.
//
// Contract: single-threaded caller (the worker's stream loop); an
// implementation may step environments in parallel internally. Reports come
// back as wire EnvSteps (episode_step 0 after a reset). Errors name the slot.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "e2eaff/v1/learner.pb.h"

namespace e2eaff::sim {

// Actions.scripted / script_applied_share (the scripted warm start).
struct ScriptedSteps {
  bool report = false;
  float applied_share = 1.f;
};

class EnvRunner {
 public:
  virtual ~EnvRunner() = default;
  virtual int action_dim() const = 0;
  // Replaces every environment with those of `assignment`; `asset_dirs` maps
  // each slot's asset hash to a local directory holding the object.
  virtual absl::Status Configure(const v1::Assignment& assignment,
                                 const std::map<std::string, std::string>& asset_dirs) = 0;
  // Resets every environment; one report per slot, in slot order.
  virtual absl::Status ResetAll(std::vector<v1::EnvStep>* reports) = 0;
  // Applies actions[i] (action_dim floats) to slot_ids[i] and advances those
  // environments one control step; resets the slots in reset_ids. Reports
  // exactly the stepped and reset slots. With script.report, each stepped
  // slot also runs its scripted controller (end-effector mode only, else
  // InvalidArgument), reports its action in EnvStep.scripted_action and, on a
  // share script.applied_share of the steps (a per-slot seeded draw),
  // applies it instead of the sent one (EnvStep.script_applied).
  virtual absl::Status Step(const std::vector<int>& slot_ids, const std::vector<float>& actions,
                            const std::vector<int>& reset_ids, const ScriptedSteps& script,
                            std::vector<v1::EnvStep>* reports) = 0;
};

}  // namespace e2eaff::sim
