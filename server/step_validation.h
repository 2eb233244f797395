// Checks a worker's report before anything of it reaches learning state.
//
// Contract: returns OK or INVALID_ARGUMENT with a message that names the field
// (e.g. "envs[3].state[17] is NaN", "envs[0].contacts_in_part.shape must be
// [n, 3] with n <= 64, got [5, 2]"). Pure function, thread-safe.
#pragma once

#include "absl/status/status.h"
#include "e2eaff/v1/learner.pb.h"

namespace e2eaff::server {

struct StepLimits {
  int state_dim = 43;
  int max_contacts = 64;
  float max_abs_coordinate_m = 100.0f;  // poses and contacts
  float max_abs_reward = 1e4f;
  int max_episode_step = 100000;
  int action_dim = 11;  // the wire's action width (EnvStep.scripted_action)
};

absl::Status ValidateEnvStep(const v1::EnvStep& step, const StepLimits& limits,
                             int index);

// Validates an action array shape [slots, action_dim] with finite values.
absl::Status ValidateFloatArray(const v1::FloatArray& array, const char* field,
                                int rows, int cols);

}  // namespace e2eaff::server
