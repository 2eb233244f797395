// Demonstration starts (ResetConfig::demo_start_share, beyond the method):
// the states of one scripted episode on an object, recorded once and shared
// by every replica of that object in a Stepper.
//
// Contract: RecordScriptedDemo builds an Env of `object` with `config` (its
// demo_start_share ignored), resets it with `seed`, runs the task's default
// scripted controller (sim_worker/controllers.h) for one episode and keeps
// FullState() before every step. When the script never meets the task's
// success criterion the result has no states and first_success_step −1:
// that object's episodes all start as the method's. Deterministic (same
// object, config, seed → the same states). Errors: config not in
// end-effector mode, or the Env failing to build or step.
#pragma once

#include <cstdint>
#include <memory>

#include "absl/status/statusor.h"
#include "sim_worker/env.h"

namespace e2eaff::sim {

absl::StatusOr<std::shared_ptr<const DemoStarts>> RecordScriptedDemo(
    std::shared_ptr<const assets::TaskObject> object, const EnvConfig& config, uint64_t seed);

}  // namespace e2eaff::sim
