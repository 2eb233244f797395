#include "server/evaluation_backend.h"

#include "absl/strings/str_cat.h"
#include "server/trainer_backend.h"

namespace e2eaff::server {

absl::Status TrainerEvalPolicy::Act(const std::vector<SlotReport>& reports,
                                    std::vector<std::vector<float>>* actions) {
  learner::StepBatch batch;
  batch.envs.reserve(reports.size());
  for (const SlotReport& r : reports) {
    learner::EnvStep s;
    s.slot = r.slot_id;
    s.object = r.object_index;
    s.now = ToLearnerState(r.step->obs(), r.step->episode_step());
    batch.envs.push_back(std::move(s));
  }
  std::lock_guard<std::mutex> lock(*mu_);
  auto result = trainer_->Act(batch, learner::ActMode::kEvaluate);
  if (!result.ok()) return result.status();
  actions->assign(reports.size(), {});
  for (size_t i = 0; i < reports.size(); ++i) {
    (*actions)[i].assign(result->actions[i].begin(), result->actions[i].end());
  }
  return absl::OkStatus();
}

namespace {
class ZeroPolicy : public EvalPolicy {
 public:
  explicit ZeroPolicy(int dim) : dim_(dim) {}
  int action_dim() const override { return dim_; }
  absl::Status Act(const std::vector<SlotReport>& reports, std::vector<std::vector<float>>* actions) override {
    actions->assign(reports.size(), std::vector<float>(dim_, 0.f));
    return absl::OkStatus();
  }
  std::string name() const override { return "policy:zero"; }

 private:
  int dim_;
};

// The workers' scripted controllers act (Actions.scripted, applied on every
// step); the zero actions sent beside them are never applied.
class WorkerScriptPolicy final : public ZeroPolicy {
 public:
  using ZeroPolicy::ZeroPolicy;
  bool workers_script() const override { return true; }
  std::string name() const override { return "policy:script"; }
};
}  // namespace

absl::StatusOr<std::unique_ptr<EvalPolicy>> MakeScriptedEvalPolicy(const std::string& name, int action_dim) {
  if (name == "zero") return std::unique_ptr<EvalPolicy>(new ZeroPolicy(action_dim));
  if (name == "script") return std::unique_ptr<EvalPolicy>(new WorkerScriptPolicy(action_dim));
  return absl::InvalidArgumentError(absl::StrCat("scripted policy '", name, "' is unknown; expected zero or script"));
}

EvaluationBackend::EvaluationBackend(EvalPolicy* policy, std::vector<int> slot_objects,
                                     std::vector<std::string> object_ids, int rounds, int64_t policy_version)
    : policy_(policy), object_ids_(std::move(object_ids)), rounds_(rounds), policy_version_(policy_version) {
  slots_.resize(slot_objects.size());
  for (size_t i = 0; i < slot_objects.size(); ++i) slots_[i].object = slot_objects[i];
}

absl::Status EvaluationBackend::Process(const std::vector<SlotReport>& reports, std::vector<Decision>* decisions) {
  std::vector<SlotReport> acting;
  std::vector<size_t> acting_index;
  decisions->assign(reports.size(), Decision{});
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const SlotReport& r : reports) {
      if (r.slot_id < 0 || r.slot_id >= static_cast<int>(slots_.size())) {
        return absl::InvalidArgumentError(absl::StrCat("evaluation: unknown slot ", r.slot_id));
      }
      if (slots_[r.slot_id].finished) {
        return absl::FailedPreconditionError(absl::StrCat("evaluation: slot ", r.slot_id,
                                                          " reported after finishing its rounds"));
      }
    }
    for (size_t i = 0; i < reports.size(); ++i) {
      const SlotReport& r = reports[i];
      SlotCount& s = slots_[r.slot_id];
      s.seen = true;  // it reports: it lives on some worker
      const v1::EnvStep& e = *r.step;
      if (e.has_outcome()) {
        s.success_this_episode = s.success_this_episode || e.success();
        if (e.done()) {
          ++s.episodes;
          if (s.success_this_episode) ++s.successes;
          s.success_this_episode = false;
          if (s.episodes >= rounds_) {
            s.finished = true;
            continue;  // held: no action
          }
        }
      }
      acting.push_back(r);
      acting_index.push_back(i);
    }
  }
  if (acting.empty()) return absl::OkStatus();
  std::vector<std::vector<float>> actions;
  if (auto st = policy_->Act(acting, &actions); !st.ok()) return st;
  if (actions.size() != acting.size()) return absl::InternalError("evaluation policy returned a wrong action count");
  for (size_t k = 0; k < acting.size(); ++k) {
    Decision& d = (*decisions)[acting_index[k]];
    d.acted = true;
    d.action = std::move(actions[k]);
  }
  return absl::OkStatus();
}

bool EvaluationBackend::ReadyForUpdate() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (complete_ || slots_.empty()) return false;
  bool all_finished = true, any_finished = false, any_idle = false;
  for (const SlotCount& s : slots_) {
    if (!s.finished && s.seen) return false;  // an episode is under way
    any_finished |= s.finished;
    any_idle |= !s.finished;
    all_finished &= s.finished;
  }
  if (all_finished) return true;
  // Every unfinished slot is idle (dropped with its worker, or never placed
  // on one): a boundary lets the hub (re)assign them. Rate-limited, because
  // the hub asks again right away while no worker can take them.
  return any_idle && any_finished &&
         std::chrono::steady_clock::now() - last_update_ >= std::chrono::seconds(1);
}

absl::StatusOr<nlohmann::json> EvaluationBackend::Update(std::vector<ReleasedAction>* released) {
  released->clear();
  std::lock_guard<std::mutex> lock(mu_);
  int finished = 0, waiting = 0, episodes = 0;
  for (SlotCount& s : slots_) {
    finished += s.finished ? 1 : 0;
    waiting += s.finished ? 0 : 1;
    episodes += s.episodes;
  }
  last_update_ = std::chrono::steady_clock::now();
  complete_ = finished == static_cast<int>(slots_.size());
  return nlohmann::json{{"evaluation_complete", complete_},
                        {"slots_finished", finished},
                        {"slots_waiting_for_a_worker", waiting},
                        {"episodes", episodes}};
}

void EvaluationBackend::DropSlots(const std::vector<int>& slot_ids) {
  std::lock_guard<std::mutex> lock(mu_);
  if (complete_) return;  // the result is final; the hub may still rebalance after the last Update
  for (int id : slot_ids) {
    if (id < 0 || id >= static_cast<int>(slots_.size())) continue;
    SlotCount& s = slots_[id];
    s.episodes = s.successes = 0;
    s.success_this_episode = false;
    s.finished = false;
    s.seen = false;
  }
}

bool EvaluationBackend::complete() const {
  std::lock_guard<std::mutex> lock(mu_);
  return complete_;
}

int EvaluationBackend::episodes_done() const {
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (const SlotCount& s : slots_) n += s.episodes;
  return n;
}

EvalResult EvaluationBackend::Result() const {
  std::lock_guard<std::mutex> lock(mu_);
  EvalResult r;
  r.rounds = rounds_;
  r.checkpoint = policy_->name();
  r.objects.resize(object_ids_.size());
  for (size_t i = 0; i < object_ids_.size(); ++i) r.objects[i].object_id = object_ids_[i];
  for (const SlotCount& s : slots_) {
    if (s.object < 0 || s.object >= static_cast<int>(r.objects.size())) continue;
    r.objects[s.object].episodes += s.episodes;
    r.objects[s.object].successes += s.successes;
  }
  FinalizeEvalResult(&r);
  return r;
}

}  // namespace e2eaff::server
