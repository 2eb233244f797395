// The evaluation run's PolicyBackend (method.md §10): the rollout hub drives
// the workers exactly as in training, but this backend answers with the
// actions of an EvalPolicy (deterministic mean actions of a checkpoint, or a
// scripted policy), records nothing for PPO, counts episodes per slot and
// holds a slot once it has finished `rounds` episodes.
//
// Contract:
//  - Episodes: a slot's episode ends with a report whose done flag is set;
//    it succeeded when any of its steps reported success. The worker resets
//    the environment itself after done (full reset of state and PD targets,
//    next seed of the slot's deterministic stream), so the rounds of one slot
//    and the replicas of one object use different, reproducible seeds.
//  - ReadyForUpdate() is true when every slot has finished its rounds
//    (Update() then returns {"evaluation_complete": true} and complete()
//    turns true), or when no episode is under way, some slots finished and
//    the others are idle — dropped with a lost worker, or never placed on a
//    worker (no capacity at the first assignment) — at most once a second:
//    Update() then returns {"evaluation_complete": false} and the hub
//    (re)assigns them at that boundary. A dropped slot restarts its rounds
//    from zero on its new environment (its seed stream restarts), so a run
//    with worker faults gives the same counts as one without.
//  - Once complete, the counts are final (later DropSlots are ignored).
//  - Result(): per object (in object-index order) episodes / successes and
//    AR / MP via eval_metrics.h.
// Threading: Process/Update/DropSlots/ReadyForUpdate from the hub's training
// thread; Result()/complete() from any thread (internally locked).
#pragma once

#include <chrono>
#include <mutex>
#include <string>
#include <vector>

#include "learner/trainer.h"
#include "server/eval_metrics.h"
#include "server/policy_backend.h"

namespace e2eaff::server {

// Produces one action per report (reports are never for held slots).
class EvalPolicy {
 public:
  virtual ~EvalPolicy() = default;
  virtual int action_dim() const = 0;
  virtual absl::Status Act(const std::vector<SlotReport>& reports, std::vector<std::vector<float>>* actions) = 0;
  virtual std::string name() const = 0;
  // True when the workers' own scripted controllers act instead (the hub
  // sends Actions.scripted; Act's actions are not applied).
  virtual bool workers_script() const { return false; }
};

// Deterministic mean actions of the trainer (Trainer::Act(kEvaluate)) under `mu`.
class TrainerEvalPolicy final : public EvalPolicy {
 public:
  TrainerEvalPolicy(learner::Trainer* trainer, std::mutex* mu, std::string name)
      : trainer_(trainer), mu_(mu), name_(std::move(name)) {}
  int action_dim() const override { return trainer_->action_dim(); }
  absl::Status Act(const std::vector<SlotReport>& reports, std::vector<std::vector<float>>* actions) override;
  std::string name() const override { return name_; }

 private:
  learner::Trainer* trainer_;
  std::mutex* mu_;
  std::string name_;
};

// Scripted policies for tests and baselines: "zero" (all-zero actions: the
// robot holds its start pose) and "script" (the workers' scripted controller
// of sim.task.warm_start_script acts: the scripts' AR and MP on a split).
// Returns InvalidArgument for other names.
absl::StatusOr<std::unique_ptr<EvalPolicy>> MakeScriptedEvalPolicy(const std::string& name, int action_dim);

class EvaluationBackend final : public PolicyBackend {
 public:
  // slot_objects[slot_id] = object index (slot ids are 0 .. n-1);
  // object_ids[object index] = catalogue id.
  EvaluationBackend(EvalPolicy* policy, std::vector<int> slot_objects, std::vector<std::string> object_ids,
                    int rounds, int64_t policy_version);

  int action_dim() const override { return policy_->action_dim(); }
  absl::Status Process(const std::vector<SlotReport>& reports, std::vector<Decision>* decisions) override;
  bool ReadyForUpdate() const override;
  absl::StatusOr<nlohmann::json> Update(std::vector<ReleasedAction>* released) override;
  void DropSlots(const std::vector<int>& slot_ids) override;
  int64_t policy_version() const override { return policy_version_; }
  bool ScriptedActing() const override { return policy_->workers_script(); }
  float ScriptAppliedShare() const override { return 1.f; }

  bool complete() const;
  // Per-object counts so far (complete ones once complete() is true).
  EvalResult Result() const;
  int episodes_done() const;

 private:
  struct SlotCount {
    int object = 0;
    int episodes = 0, successes = 0;
    bool success_this_episode = false;
    bool finished = false;
    bool seen = false;  // reported since construction / its last drop
  };
  EvalPolicy* policy_;
  std::vector<std::string> object_ids_;
  int rounds_;
  int64_t policy_version_;
  mutable std::mutex mu_;
  std::vector<SlotCount> slots_;
  bool complete_ = false;
  std::chrono::steady_clock::time_point last_update_ = std::chrono::steady_clock::now();
};

}  // namespace e2eaff::server
