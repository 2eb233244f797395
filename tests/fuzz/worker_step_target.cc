// Fuzz target of the checks of a worker's report (server/step_validation.h).
//
// Input: a serialized v1::WorkerStep (the `step` of a Learner.Rollout
// WorkerMessage). Unparsable bytes are dropped, as gRPC drops them. Every
// env step goes through ValidateEnvStep with the default limits and its
// contacts through ValidateFloatArray.
// Checks, for every env step that ValidateEnvStep accepts, the promises the
// learner relies on: the observation (and the terminal one when done) has
// state_dim finite values and finite poses within the coordinate bound; the
// reward is finite within max_abs_reward; contacts are [n, 3] with
// n <= max_contacts and finite.
#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "e2eaff/v1/learner.pb.h"
#include "server/step_validation.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {
namespace {

bool FiniteWithin(float v, float bound) { return std::isfinite(v) && std::fabs(v) <= bound; }

void CheckObservation(const v1::EnvObservation& o, const server::StepLimits& limits, const std::string& what) {
  FuzzCheck(o.state_size() == limits.state_dim, absl::StrCat(what, ".state has ", o.state_size(), " values"));
  for (float v : o.state()) FuzzCheck(std::isfinite(v), absl::StrCat(what, ".state is not finite"));
  for (const v1::Pose* p : {&o.object_pose(), &o.part_pose(), &o.hand_pose(), &o.finger1_pose(),
                            &o.finger2_pose()}) {
    FuzzCheck(FiniteWithin(p->px(), limits.max_abs_coordinate_m) &&
                  FiniteWithin(p->py(), limits.max_abs_coordinate_m) &&
                  FiniteWithin(p->pz(), limits.max_abs_coordinate_m),
              absl::StrCat(what, ": a pose position is out of bounds"));
    const double n2 = double(p->qw()) * p->qw() + double(p->qx()) * p->qx() + double(p->qy()) * p->qy() +
                      double(p->qz()) * p->qz();
    FuzzCheck(std::isfinite(n2) && std::fabs(n2 - 1.0) <= 1e-3, absl::StrCat(what, ": a quaternion is not unit"));
  }
  FuzzCheck(FiniteWithin(o.joint_q(), limits.max_abs_coordinate_m) &&
                FiniteWithin(o.joint_qdot(), limits.max_abs_coordinate_m),
            absl::StrCat(what, ": joint state out of bounds"));
}

}  // namespace

int WorkerStepTarget(const uint8_t* data, size_t size) {
  v1::WorkerStep step;
  if (!step.ParseFromArray(data, static_cast<int>(size))) return 0;
  const server::StepLimits limits;
  for (int i = 0; i < step.envs_size(); ++i) {
    const v1::EnvStep& e = step.envs(i);
    const auto& c = e.contacts_in_part();
    if (c.shape_size() == 2 && c.shape(0) >= 0 && c.shape(0) <= limits.max_contacts && c.shape(1) == 3) {
      (void)server::ValidateFloatArray(c, "contacts_in_part", static_cast<int>(c.shape(0)), 3);
    }
    if (!server::ValidateEnvStep(e, limits, i).ok()) continue;
    const std::string what = absl::StrCat("envs[", i, "]");
    FuzzCheck(e.slot_id() >= 0, what + ": negative slot id");
    FuzzCheck(e.episode_step() >= 0 && e.episode_step() <= limits.max_episode_step, what + ": episode_step");
    CheckObservation(e.obs(), limits, what + ".obs");
    if (!e.has_outcome()) continue;
    FuzzCheck(FiniteWithin(e.reward(), limits.max_abs_reward), what + ": reward out of bounds");
    FuzzCheck(e.scripted_action_size() == 0 || e.scripted_action_size() == limits.action_dim,
              what + ": scripted_action width");
    for (float v : e.scripted_action()) FuzzCheck(FiniteWithin(v, 1.0f), what + ": scripted_action value");
    FuzzCheck(std::isfinite(e.part_displacement()), what + ": part_displacement");
    FuzzCheck(!e.script_applied() || e.scripted_action_size() > 0, what + ": script_applied without a label");
    if (e.done()) CheckObservation(e.terminal(), limits, what + ".terminal");
    if (c.values_size() != 0) {
      FuzzCheck(c.shape_size() == 2 && c.shape(1) == 3 && c.shape(0) <= limits.max_contacts &&
                    c.values_size() == c.shape(0) * 3,
                what + ": contacts shape");
      for (float v : c.values()) FuzzCheck(FiniteWithin(v, limits.max_abs_coordinate_m), what + ": contact");
    }
  }
  return 0;
}

}  // namespace e2eaff::fuzz
