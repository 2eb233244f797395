// Demonstration replay (learner.variant.demo_replay_capacity, beyond the
// method): a uniform sample of the scripted warm start's samples - the
// observation cloud, the policy state and the script's action (with
// warm_start_dagger also the states the policy reached, script-labelled) - kept after
// the warm start, so that PPO can go on cloning them (the behaviour-cloning
// term of PpoUpdate, RolloutBatch::demo_*, as in DAPG: Rajeswaran et al.
// 2018) instead of forgetting the skill it was handed.
//
// Contract: Add offers the rows of a batch whose `keep` entry is > 0.5 and
// keeps a uniform sample of every row offered so far (reservoir sampling,
// at most `capacity` rows); Sample draws n rows uniformly with replacement.
// All tensors are CPU float: cloud [n, P, 6], state [n, S], label [n, A].
// Memory: capacity x (6 P + S + A) floats, allocated as rows arrive.
// Save/Load round-trip through a torch archive; Load checks the shapes
// against this replay's and fails, leaving it unchanged, otherwise.
// Threading: not thread-safe; the trainer's learning side owns it.
#pragma once

#include <cstdint>
#include <random>

#include <torch/torch.h>

#include "absl/status/status.h"

namespace e2eaff::learner {

class DemoReplay {
 public:
  DemoReplay(int64_t capacity, int64_t points, int64_t state_dim, int64_t action_dim);

  void Add(const torch::Tensor& cloud, const torch::Tensor& state, const torch::Tensor& label,
           const torch::Tensor& keep, std::mt19937_64& rng);
  void Sample(int64_t n, std::mt19937_64& rng, torch::Tensor* cloud, torch::Tensor* state,
              torch::Tensor* label) const;

  int64_t size() const { return size_; }
  int64_t offered() const { return offered_; }  // rows offered since the start
  int64_t capacity() const { return capacity_; }

  void Save(torch::serialize::OutputArchive* archive) const;
  absl::Status Load(torch::serialize::InputArchive* archive);

 private:
  void Grow(int64_t rows);

  int64_t capacity_, points_, state_dim_, action_dim_;
  int64_t size_ = 0, offered_ = 0;
  torch::Tensor cloud_, state_, label_;  // the first size_ rows are kept ones
};

}  // namespace e2eaff::learner
