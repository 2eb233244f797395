// The learner's networks (internal header: includes torch).
//
// ContactPredictor: PointNet++ SSG segmentation of method.md §7. Input
//   points[B,N,4] = object-frame xyz (metres) + target mask; output
//   scores[B,N] in (0,1) (sigmoid). Grouping coordinates are the xyz
//   centred and scaled to the unit sphere per cloud (config normalize_xyz).
//   Shared MLPs are Linear + BatchNorm1d + ReLU over flattened points (a 1x1
//   conv written as one GEMM). BN makes outputs depend on the batch in
//   train(); use eval() for per-cloud results.
// ActorCritic: shared PointNet backbone + actor and critic heads (§7).
//   Input cloud[B,P,6] = xyz (world - root), mask, affordance, finger flag;
//   state[B,S]. Output mean[B,A], log_std[A] (state independent, learned),
//   value[B].
// PolicyNet: the interface the PPO core trains (ActorCritic implements it;
//   tests use a small MLP).
// Threading: a module is not safe for concurrent use; one caller at a time.
#pragma once

#include <vector>

#include <torch/torch.h>

#include "learner/config.h"

namespace e2eaff::learner {

struct PolicyOut {
  torch::Tensor mean;     // [B,A]
  torch::Tensor log_std;  // [A]
  torch::Tensor value;    // [B], in the returns' units
  // [B]: what the critic's loss compares with its target. With
  // ActorCriticConfig::value_norm the normalised prediction, (value - mu) /
  // sigma; otherwise (and when a PolicyNet leaves it undefined) `value`.
  torch::Tensor value_raw;
};

class PolicyNet : public torch::nn::Module {
 public:
  virtual PolicyOut Evaluate(const torch::Tensor& cloud, const torch::Tensor& state) = 0;
  // Matmul FLOPs of one forward pass per sample (2*m*n*k), for the benches.
  virtual double ForwardFlopsPerSample() const = 0;
};

// Linear (+ optional BN) (+ ReLU) stack applied to [M, C] rows.
class SharedMlpImpl : public torch::nn::Module {
 public:
  SharedMlpImpl(int in, const std::vector<int>& widths, bool batch_norm, double bn_momentum, double bn_eps);
  torch::Tensor forward(torch::Tensor x);  // x: [M, in] -> [M, widths.back()]
  double Flops() const { return flops_; }  // per row
  // Each layer's weight [out, in] and bias [out] (undefined with batch norm).
  std::vector<torch::Tensor> Weights() const;
  std::vector<torch::Tensor> Biases() const;

 private:
  std::vector<torch::nn::Linear> linears_;
  std::vector<torch::nn::BatchNorm1d> norms_;
  double flops_ = 0;
};
TORCH_MODULE(SharedMlp);

class ContactPredictorImpl : public torch::nn::Module {
 public:
  explicit ContactPredictorImpl(const ContactPredictorConfig& config);
  torch::Tensor forward(const torch::Tensor& points);  // [B,N,4] -> [B,N]
  // Matmul FLOPs of a forward pass for one cloud of n points.
  double ForwardFlops(int64_t n) const;

 private:
  ContactPredictorConfig config_;
  std::vector<SharedMlp> sa_mlps_;
  std::vector<SharedMlp> fp_mlps_;
  SharedMlp head_bn_{nullptr};
  torch::nn::Linear head1_{nullptr}, head2_{nullptr};
};
TORCH_MODULE(ContactPredictor);

class ActorCriticImpl : public PolicyNet {
 public:
  ActorCriticImpl(const ActorCriticConfig& config, int points, int state_dim);
  PolicyOut Evaluate(const torch::Tensor& cloud, const torch::Tensor& state) override;
  double ForwardFlopsPerSample() const override;
  // Multiplies the critic's output layer (weight and bias) by k: the value
  // in units k times the current ones (a fork that changes
  // PpoConfig::reward_scale).
  // With value_norm, the statistics are scaled instead (mu k, sigma |k|).
  void ScaleValueOutput(float k);
  // value_norm: the mean and std of the returns the critic is normalised by
  // (0 and 1 before the first update).
  std::pair<double, double> ValueNormMeanStd() const;
  // value_norm: folds `returns` (the critic's units) into the running
  // moments with weight 1 - value_norm_decay and rescales the output layer
  // so that `value` is unchanged for every input (PopArt's preservation).
  void UpdateValueNorm(const torch::Tensor& returns);

 private:
  ActorCriticConfig config_;
  int points_;
  SharedMlp point_mlp_{nullptr}, global_mlp_{nullptr};
  torch::nn::Sequential actor_{nullptr}, critic_{nullptr};
  torch::Tensor log_std_;
  // value_norm: [EMA of returns, EMA of returns^2, EMA weight] (debiased
  // moments = the first two / the third). A buffer: copied with the
  // parameters to the acting side and saved in checkpoints.
  torch::Tensor value_stats_;
  double head_flops_ = 0;
};
TORCH_MODULE(ActorCritic);

}  // namespace e2eaff::learner
