// PPO core (method.md §8), internal header (includes torch).
//
// ComputeGae: rewards/values/dones [T,E] (done = episode ended after step t;
// timeout bootstraps are already folded into rewards), last_values [E] =
// V(s_T) -> returns and advantages [T,E]:
//   delta_t = r_t + gamma * V_{t+1} * (1 - done_t) - V_t,
//   A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}, R_t = A_t + V_t.
// PpoUpdate: `epochs` passes over a random permutation split into
// `minibatches`; per minibatch: clipped surrogate, value loss (unclipped) x
// value_coef, minus entropy x entropy_coef; adaptive-KL lr (KL of the old vs
// new Gaussian, mean over samples, computed before the step:
// KL > kl_high -> lr / factor, KL < kl_low -> lr * factor, clamped to
// [lr_min, lr_max]); grad-norm clipping; one Adam step (skipped, and
// counted in nonfinite_steps, when the gradient norm is not finite). Advantages are
// normalised over the whole batch first. The ratio and the KL are taken
// against the stored behaviour policy (old_logp, old_mean, old_log_std) of
// each sample; with lag_correction = "decoupled", samples of policy_lag > 0
// are instead clipped around the policy as it is at the call (one extra
// forward pass) and their surrogate weighted by proximal / behaviour
// probability. The permutation comes from `rng`
// (so a run is reproducible). `lr` is read and updated in place.
// Threading: one caller at a time; uses torch's intra-op threads. With
// `replicas` (modules of the policy's architecture; their values are
// overwritten) the micro-batches of each minibatch, and the chunks of the
// decoupled forward pass, are shared among 1 + replicas.size() threads, each
// computing on its own module; the gradients are summed in micro-batch order,
// so the result equals that without replicas (up to the sign of zeros).
#pragma once

#include <random>
#include <vector>

#include <torch/torch.h>

#include "learner/config.h"
#include "learner/networks.h"

namespace e2eaff::learner {

struct RolloutBatch {
  torch::Tensor cloud;       // [M,P,6] (may be an empty [M,0,6] for non-point policies)
  torch::Tensor state;       // [M,S]
  torch::Tensor actions;     // [M,A] (unclipped samples)
  torch::Tensor old_logp;    // [M]
  torch::Tensor old_mean;    // [M,A]
  torch::Tensor old_log_std; // [A], or [M,A]: the behaviour policy's per sample
  torch::Tensor returns;     // [M]: the critic's targets, in the units of PolicyOut::value_raw
  torch::Tensor advantages;  // [M]
  torch::Tensor policy_lag;  // optional [M]: versions between the behaviour and the trained policy
  // Optional [M]: 1 = the action is a scripted one (behaviour cloning: loss
  // bc_coef * sum_a (mean - action)^2 instead of the clipped surrogate; the
  // adaptive lr and the clip fraction count only the other samples).
  torch::Tensor scripted;
  // Optional [M] and [M,A]: 1 = a PPO sample that also has a scripted label
  // (the auxiliary behaviour-cloning term bc_aux_coef * sum_a (mean - label)^2
  // is added to its loss).
  torch::Tensor labelled, labels;
  // Optional demonstration rows for a behaviour-cloning term (DemoReplay):
  // demo_cloud [D,P,6], demo_state [D,S], demo_label [D,A]. Minibatch step s
  // (of epochs x minibatches) takes rows [s d, (s + 1) d), d = D / steps, and
  // adds demo_coef x their mean of sum_a (mean - label)^2 to its loss.
  torch::Tensor demo_cloud, demo_state, demo_label;
  float demo_coef = 0.f;
  // The critic alone learns: the loss is value_coef x the value loss, and
  // only parameters named "critic*" step (the others' gradients are
  // dropped). No scripted, labelled or demonstration rows.
  bool critic_only = false;
};

struct PpoStats {
  double policy_loss = 0, value_loss = 0, entropy = 0, kl = 0, lr = 0, clip_fraction = 0;
  int minibatch_steps = 0;
  // max |ratio - 1| in the first minibatch, before any step, over samples of
  // lag 0 (acted by the policy being trained: 1 up to rounding) and of lag >= 1
  // (acted by an older one); -1 when the minibatch has none (or no policy_lag).
  double first_ratio_dev_current = -1, first_ratio_dev_lagged = -1;
  // Decoupled lag correction: range of the proximal / behaviour weights
  // (1 / 1 when no sample was lagged).
  double behaviour_weight_min = 1, behaviour_weight_max = 1;
  int64_t scripted_samples = 0;
  double bc_loss = 0;  // squared error of the scripted samples' mean, averaged over the minibatch steps
  int64_t labelled_samples = 0;
  double bc_aux_loss = 0;  // the same for the labelled samples (before bc_aux_coef)
  int nonfinite_steps = 0;  // minibatch steps skipped: the gradient was not finite
  int64_t demo_samples = 0;  // demonstration rows trained (RolloutBatch::demo_*)
  double demo_loss = 0;      // their squared error (before demo_coef), averaged over the minibatch steps
  double helper_cpu_seconds = 0;  // CPU time of the replicas' threads (not the caller's; not their OpenMP teams')
};

void ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values, const torch::Tensor& dones,
                const torch::Tensor& last_values, float gamma, float lambda, torch::Tensor* returns,
                torch::Tensor* advantages);

torch::Tensor GaussianLogProb(const torch::Tensor& a, const torch::Tensor& mean, const torch::Tensor& log_std);
// The same density for one action of n entries, in plain float arithmetic:
// the acting path calls it once per environment, where the tensor version's
// half-dozen dispatched ops cost more than the sum itself.
float GaussianLogProbRow(const float* a, const float* mean, const float* log_std, int64_t n);

// bc_coef weights the scripted samples' loss, bc_aux_coef the labelled
// samples' auxiliary term; epochs_override > 0 replaces config.epochs (the
// warm start's passes).
PpoStats PpoUpdate(const PpoConfig& config, PolicyNet& policy, torch::optim::Adam& optimizer, RolloutBatch batch,
                   double* lr, std::mt19937_64& rng, const torch::Device& device, float bc_coef = 1.f,
                   int epochs_override = 0, float bc_aux_coef = 0.f, const std::vector<PolicyNet*>& replicas = {});

}  // namespace e2eaff::learner
