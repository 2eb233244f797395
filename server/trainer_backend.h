// PolicyBackend implemented by learner::Trainer: converts wire reports into
// the learner's EnvSteps and back. Every call holds `mu`, the mutex that also
// serialises queries, status and checkpoints on the same Trainer.
#pragma once

#include <memory>
#include <mutex>

#include "learner/trainer.h"
#include "server/policy_backend.h"

namespace e2eaff::server {

class LockedTrainerBackend final : public PolicyBackend {
 public:
  LockedTrainerBackend(learner::Trainer* trainer, std::mutex* mu) : trainer_(trainer), mu_(mu) {}

  int action_dim() const override { return trainer_->action_dim(); }
  absl::Status Process(const std::vector<SlotReport>& reports,
                       std::vector<Decision>* decisions) override;
  bool ReadyForUpdate() const override {
    std::lock_guard<std::mutex> lock(*mu_);
    return trainer_->ReadyForUpdate();
  }
  absl::StatusOr<nlohmann::json> Update(std::vector<ReleasedAction>* released) override;
  void DropSlots(const std::vector<int>& slot_ids) override;
  bool SupportsOverlap() const override { return true; }
  void SetUpdateDoneCallback(std::function<void()> callback) override;
  absl::Status StartUpdate(std::vector<ReleasedAction>* released) override;
  absl::StatusOr<nlohmann::json> FinishUpdate() override;
  int64_t policy_version() const override {
    std::lock_guard<std::mutex> lock(*mu_);
    return trainer_->policy_version();
  }
  bool ScriptedActing() const override {
    std::lock_guard<std::mutex> lock(*mu_);
    return trainer_->ScriptedActing();
  }
  float ScriptAppliedShare() const override {
    std::lock_guard<std::mutex> lock(*mu_);
    return trainer_->ScriptAppliedShare();
  }

 private:
  learner::Trainer* trainer_;
  std::mutex* mu_;
};

// Wire observation -> learner state (exposed for the evaluator and tests).
// episode_step: EnvStep.episode_step of the step that carried obs.
learner::EnvState ToLearnerState(const v1::EnvObservation& obs, int episode_step);

}  // namespace e2eaff::server
