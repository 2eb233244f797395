#include "sim_worker/demo_starts.h"

#include "absl/strings/str_cat.h"
#include "sim_worker/controllers.h"

namespace e2eaff::sim {

absl::StatusOr<std::shared_ptr<const DemoStarts>> RecordScriptedDemo(
    std::shared_ptr<const assets::TaskObject> object, const EnvConfig& config, uint64_t seed) {
  if (config.control.mode != ControlMode::kEndEffector)
    return absl::InvalidArgumentError("RecordScriptedDemo: the scripts need control.mode end_effector");
  EnvConfig plain = config;
  plain.reset.demo_start_share = 0.0;
  auto env = Env::Create(std::move(object), plain, seed);
  if (!env.ok()) return env.status();
  std::unique_ptr<Controller> script = MakeScriptedController(DefaultScript(config.task.task));
  script->Reset();
  auto demo = std::make_shared<DemoStarts>();
  StepResult r;
  while (true) {
    demo->states.push_back((*env)->FullState());
    if (auto st = (*env)->Step(script->Act(**env), &r); !st.ok()) {
      return absl::InternalError(absl::StrCat("scripted demonstration on ", (*env)->object().id, ": ", st.message()));
    }
    if (r.success && demo->first_success_step < 0) demo->first_success_step = r.step;
    if (r.done) break;
  }
  if (demo->first_success_step < 0) demo->states.clear();
  return std::shared_ptr<const DemoStarts>(std::move(demo));
}

}  // namespace e2eaff::sim
