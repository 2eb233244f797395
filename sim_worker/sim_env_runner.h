// The EnvRunner backed by the Simbody environments of this folder.
#pragma once

#include <memory>

#include "sim_worker/env_runner.h"

namespace e2eaff::sim {

std::unique_ptr<EnvRunner> MakeSimEnvRunner(int threads);

}  // namespace e2eaff::sim
