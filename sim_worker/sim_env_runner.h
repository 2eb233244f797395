// The EnvRunner backed by the Simbody environments of this folder.
#pragma once

#include <memory>
#include <string>

#include "e2eaff/v1/learner.pb.h"
#include "sim_worker/env.h"
#include "sim_worker/env_runner.h"

namespace e2eaff::sim {

// Recording of the episodes the worker runs (sim_worker --record-episodes):
// each finished episode of each slot, as the episode JSON of
// sim_worker/episode.h (poses per step, reward terms, grasp and success
// flags), to dir/<object>-slot<id>-ep<n>.json, until `limit` files are
// written. Empty dir: no recording. An episode cut short by a reset or a new
// assignment is not written.
struct EpisodeRecording {
  std::string dir;
  int limit = 16;
};

std::unique_ptr<EnvRunner> MakeSimEnvRunner(int threads, EpisodeRecording recording = {});

// The diagnostics of one step's report (EnvStep fields 11–14: reward terms,
// near_handle, grasped, part_displacement), as the runner sends them.
void FillStepDiagnostics(const StepResult& r, v1::EnvStep* e);

}  // namespace e2eaff::sim
