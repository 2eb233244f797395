// Many environments in one process: E Envs (any objects of one task) stepped
// in parallel on a persistent pool of T threads.
//
// Contract:
//  - Create() builds env i for objects[i] with seed SplitMix(base_seed + i);
//    environments of the same object share the one immutable TaskObject (and,
//    with ResetConfig::demo_start_share > 0, its one scripted demonstration).
//  - Step(actions) takes E·action_dim doubles (row i = env i's action),
//    advances every env one control step and writes E results, in env order.
//    With auto_reset, an env that reports done is reset at once and its
//    result carries next_episode (the new episode's first observation).
//    The first failing env's Status is returned (other envs still stepped).
//  - Results do not depend on the thread count or scheduling (each env is
//    stepped by exactly one thread per call, from its own state).
//  - Not thread-safe itself: one caller at a time. The pool threads live as
//    long as the Stepper.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "sim_worker/env.h"

namespace e2eaff::sim {

struct StepperOptions {
  int threads = 1;         // including the calling thread
  bool auto_reset = true;
  bool record_link_poses = false;  // fill StepResult::link_poses (episode recording)
};

uint64_t SplitMix64(uint64_t x);

class Stepper {
 public:
  static absl::StatusOr<std::unique_ptr<Stepper>> Create(
      const std::vector<std::shared_ptr<const assets::TaskObject>>& objects,
      const EnvConfig& config, uint64_t base_seed, const StepperOptions& options = {});
  ~Stepper();
  Stepper(const Stepper&) = delete;
  Stepper& operator=(const Stepper&) = delete;

  int size() const { return static_cast<int>(envs_.size()); }
  int action_dim() const;
  absl::Status Step(const std::vector<double>& actions, std::vector<StepResult>* results);
  // Steps only the envs listed (distinct indices); row k of actions and
  // results[k] belong to envs[k].
  absl::Status StepSome(const std::vector<int>& envs, const std::vector<double>& actions,
                        std::vector<StepResult>* results);
  void ResetAll();
  // Envs whose object has a successful scripted demonstration (demo starts
  // on; ResetConfig::demo_start_share), out of size().
  int demo_envs() const { return demo_envs_; }
  Env& env(int i) { return *envs_[i]; }
  const Env& env(int i) const { return *envs_[i]; }

 private:
  Stepper() = default;
  void Worker();
  void RunJobs();
  absl::Status Run(const std::vector<int>* indices, int jobs, const std::vector<double>& actions,
                   std::vector<StepResult>* results);

  std::vector<std::unique_ptr<Env>> envs_;
  int demo_envs_ = 0;
  StepperOptions options_;
  std::vector<std::thread> threads_;
  std::mutex mu_;
  std::condition_variable cv_start_, cv_done_;
  uint64_t generation_ = 0;
  int active_workers_ = 0;
  bool stop_ = false;
  // Current job.
  const std::vector<double>* actions_ = nullptr;
  std::vector<StepResult>* results_ = nullptr;
  std::vector<absl::Status> statuses_;
  const std::vector<int>* indices_ = nullptr;  // null: every env, in order
  int jobs_ = 0;
  std::atomic<int> next_{0};
};

}  // namespace e2eaff::sim
