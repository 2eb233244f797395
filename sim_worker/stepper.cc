#include "sim_worker/stepper.h"

#include <map>

#include "sim_worker/demo_starts.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace e2eaff::sim {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

absl::StatusOr<std::unique_ptr<Stepper>> Stepper::Create(
    const std::vector<std::shared_ptr<const assets::TaskObject>>& objects,
    const EnvConfig& config, uint64_t base_seed, const StepperOptions& options) {
  if (objects.empty()) return absl::InvalidArgumentError("Stepper: objects is empty");
  if (options.threads < 1 || options.threads > 256)
    return absl::InvalidArgumentError(absl::StrCat("Stepper: threads must be in [1, 256], got ", options.threads));
  std::unique_ptr<Stepper> s(new Stepper());
  s->options_ = options;
  for (size_t i = 0; i < objects.size(); ++i) {
    auto env = Env::Create(objects[i], config, SplitMix64(base_seed + i));
    if (!env.ok()) {
      return absl::Status(env.status().code(), absl::StrCat("Stepper: env ", i, ": ", env.status().message()));
    }
    s->envs_.push_back(std::move(*env));
  }
  if (config.reset.demo_start_share > 0) {
    // One scripted episode per distinct object, env seed 1 (as the scripts'
    // measured success table), shared by its replicas.
    std::map<const assets::TaskObject*, std::shared_ptr<const DemoStarts>> demos;
    for (size_t i = 0; i < objects.size(); ++i) {
      auto& demo = demos[objects[i].get()];
      if (!demo) {
        auto recorded = RecordScriptedDemo(objects[i], config, 1);
        if (!recorded.ok()) {
          return absl::Status(recorded.status().code(),
                              absl::StrCat("Stepper: env ", i, ": demo starts: ", recorded.status().message()));
        }
        demo = *recorded;
      }
      s->envs_[i]->SetDemoStarts(demo);
      if (!demo->states.empty()) ++s->demo_envs_;
    }
  }
  s->statuses_.resize(objects.size());
  for (int t = 1; t < options.threads; ++t) s->threads_.emplace_back([p = s.get()] { p->Worker(); });
  return s;
}

Stepper::~Stepper() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  cv_start_.notify_all();
  for (auto& t : threads_) t.join();
}

int Stepper::action_dim() const { return envs_.front()->action_dim(); }

void Stepper::RunJobs() {
  const int dim = action_dim();
  for (;;) {
    const int k = next_.fetch_add(1);
    if (k >= jobs_) break;
    const int i = indices_ != nullptr ? (*indices_)[k] : k;
    StepResult& r = (*results_)[k];
    r.next_episode.reset();
    statuses_[k] = envs_[i]->Step(actions_->data() + static_cast<size_t>(k) * dim, dim, &r);
    if (statuses_[k].ok() && options_.record_link_poses) r.link_poses = envs_[i]->LinkPoses();
    if (statuses_[k].ok() && r.done && options_.auto_reset) r.next_episode = envs_[i]->Reset();
  }
}

void Stepper::Worker() {
  uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_start_.wait(l, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    RunJobs();
    {
      std::lock_guard<std::mutex> l(mu_);
      if (--active_workers_ == 0) cv_done_.notify_one();
    }
  }
}

absl::Status Stepper::Step(const std::vector<double>& actions, std::vector<StepResult>* results) {
  return Run(nullptr, size(), actions, results);
}

absl::Status Stepper::StepSome(const std::vector<int>& envs, const std::vector<double>& actions,
                               std::vector<StepResult>* results) {
  std::vector<bool> seen(size(), false);
  for (int i : envs) {
    if (i < 0 || i >= size()) {
      return absl::InvalidArgumentError(absl::StrCat("Stepper::StepSome: env index ", i, " outside [0, ", size(), ")"));
    }
    if (seen[i]) return absl::InvalidArgumentError(absl::StrCat("Stepper::StepSome: env ", i, " given twice"));
    seen[i] = true;
  }
  return Run(&envs, static_cast<int>(envs.size()), actions, results);
}

absl::Status Stepper::Run(const std::vector<int>* indices, int jobs, const std::vector<double>& actions,
                          std::vector<StepResult>* results) {
  if (results == nullptr) return absl::InvalidArgumentError("Stepper::Step: results is null");
  const size_t want = static_cast<size_t>(jobs) * action_dim();
  if (actions.size() != want)
    return absl::InvalidArgumentError(absl::StrCat("Stepper::Step: actions must hold ", jobs, " x ", action_dim(), " = ", want, " values, got ", actions.size()));
  results->resize(jobs);
  statuses_.assign(jobs, absl::OkStatus());
  actions_ = &actions;
  results_ = results;
  indices_ = indices;
  jobs_ = jobs;
  next_.store(0);
  {
    std::lock_guard<std::mutex> l(mu_);
    active_workers_ = static_cast<int>(threads_.size());
    ++generation_;
  }
  cv_start_.notify_all();
  RunJobs();
  {
    std::unique_lock<std::mutex> l(mu_);
    cv_done_.wait(l, [&] { return active_workers_ == 0; });
  }
  indices_ = nullptr;
  for (int k = 0; k < jobs; ++k) {
    if (!statuses_[k].ok()) {
      const int i = indices != nullptr ? (*indices)[k] : k;
      return absl::Status(statuses_[k].code(), absl::StrCat("env ", i, ": ", statuses_[k].message()));
    }
  }
  return absl::OkStatus();
}

void Stepper::ResetAll() {
  for (auto& e : envs_) e->Reset();
}

}  // namespace e2eaff::sim
