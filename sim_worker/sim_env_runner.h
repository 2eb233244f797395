// The EnvRunner backed by the Simbody environments of this folder.
#pragma once

#include <memory>

#include "e2eaff/v1/learner.pb.h"
#include "sim_worker/env.h"
#include "sim_worker/env_runner.h"

namespace e2eaff::sim {

std::unique_ptr<EnvRunner> MakeSimEnvRunner(int threads);

// The diagnostics of one step's report (EnvStep fields 11–14: reward terms,
// near_handle, grasped, part_displacement), as the runner sends them.
void FillStepDiagnostics(const StepResult& r, v1::EnvStep* e);

}  // namespace e2eaff::sim
