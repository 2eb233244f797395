// GAE against a hand computation; PPO learns a small continuous-control
// problem (a 2-D point mass reaching a goal, observed as goal - position).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <random>

#include "learner/networks.h"
#include "learner/ppo.h"

namespace e2eaff::learner {
namespace {

TEST(Gae, MatchesHandComputation) {
  // T=3, E=1: rewards 1,2,3; values .5,.6,.7; done after t=1; V(s_3)=.8
  torch::Tensor r = torch::tensor({1.f, 2.f, 3.f}).view({3, 1});
  torch::Tensor v = torch::tensor({.5f, .6f, .7f}).view({3, 1});
  torch::Tensor d = torch::tensor({0.f, 1.f, 0.f}).view({3, 1});
  torch::Tensor lv = torch::tensor({.8f});
  torch::Tensor ret, adv;
  const float g = 0.9f, l = 0.8f;
  ComputeGae(r, v, d, lv, g, l, &ret, &adv);
  const float d2 = 3 + g * .8f - .7f;
  const float d1 = 2 - .6f;  // done: no bootstrap
  const float d0 = 1 + g * .6f - .5f;
  const float a2 = d2, a1 = d1, a0 = d0 + g * l * a1;
  EXPECT_NEAR(adv[2][0].item<float>(), a2, 1e-6);
  EXPECT_NEAR(adv[1][0].item<float>(), a1, 1e-6);
  EXPECT_NEAR(adv[0][0].item<float>(), a0, 1e-6);
  EXPECT_NEAR(ret[0][0].item<float>(), a0 + .5f, 1e-6);
}

// The acting path's per-row density equals the tensor one PPO's ratio uses
// (to float rounding), for any std, including entries far in the tails.
TEST(GaussianLogProb, RowEqualsTheTensorForm) {
  torch::manual_seed(3);
  const int64_t B = 7, A = 11;
  torch::Tensor mean = torch::randn({B, A}), log_std = torch::linspace(-3.f, 1.f, A);
  torch::Tensor a = mean + 4.f * torch::randn({B, A}) * log_std.exp();
  torch::Tensor ref = GaussianLogProb(a, mean, log_std);
  for (int64_t i = 0; i < B; ++i) {
    const float row = GaussianLogProbRow(a.data_ptr<float>() + i * A, mean.data_ptr<float>() + i * A,
                                         log_std.data_ptr<float>(), A);
    EXPECT_NEAR(row, ref[i].item<float>(), 1e-4f * std::max(1.f, std::abs(ref[i].item<float>()))) << i;
  }
}

class MlpPolicy : public PolicyNet {
 public:
  MlpPolicy(int obs, int act) {
    body_ = register_module("body", torch::nn::Sequential(torch::nn::Linear(obs, 64), torch::nn::Tanh(),
                                                           torch::nn::Linear(64, 64), torch::nn::Tanh()));
    mu_ = register_module("mu", torch::nn::Linear(64, act));
    v_ = register_module("v", torch::nn::Linear(64, 1));
    log_std_ = register_parameter("log_std", torch::full({act}, -0.5f));
  }
  PolicyOut Evaluate(const torch::Tensor&, const torch::Tensor& state) override {
    torch::Tensor h = body_->forward(state);
    return {mu_->forward(h), log_std_, v_->forward(h).squeeze(-1), {}};  // value_raw: `value`
  }
  double ForwardFlopsPerSample() const override { return 0; }

 private:
  torch::nn::Sequential body_{nullptr};
  torch::nn::Linear mu_{nullptr}, v_{nullptr};
  torch::Tensor log_std_;
};

TEST(Ppo, LearnsPointMassReaching) {
  torch::manual_seed(1);
  torch::set_num_threads(1);
  const int E = 64, T = 16, kEpisode = 32;
  PpoConfig cfg;
  cfg.horizon = T;
  cfg.micro_batch = 0;  // one pass per minibatch: the MLP is tiny
  cfg.minibatches = 4;
  cfg.epochs = 4;
  cfg.lr = 1e-3;
  cfg.lr_max = 3e-3;
  cfg.kl_high = 0.05;  // a looser band than the method's: a tiny MLP moves more per step
  cfg.kl_low = 0.01;
  cfg.value_coef = 1.f;
  auto policy = std::make_shared<MlpPolicy>(2, 2);
  torch::optim::Adam opt(policy->parameters(), torch::optim::AdamOptions(cfg.lr));
  double lr = cfg.lr;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::normal_distribution<float> nd(0.f, 1.f);
  std::vector<float> pos(E * 2), goal(E * 2);
  std::vector<int> t(E, 0);
  auto reset = [&](int e) {
    for (int k = 0; k < 2; ++k) { pos[e * 2 + k] = u(rng); goal[e * 2 + k] = u(rng); }
    t[e] = 0;
  };
  for (int e = 0; e < E; ++e) reset(e);
  auto obs = [&]() {
    torch::Tensor o = torch::empty({E, 2});
    for (int e = 0; e < E; ++e)
      for (int k = 0; k < 2; ++k) o[e][k] = goal[e * 2 + k] - pos[e * 2 + k];
    return o;
  };
  double first_return = 0, last_return = 0;
  const int kUpdates = 70;
  double tail_sum = 0;
  for (int it = 0; it < kUpdates; ++it) {
    std::vector<torch::Tensor> S, Aa, LP, MU, V, R, D;
    double rsum = 0;
    torch::Tensor o = obs();
    torch::Tensor log_std;
    for (int step = 0; step < T; ++step) {
      PolicyOut out;
      {
        torch::NoGradGuard ng;
        out = policy->Evaluate(torch::Tensor(), o);
      }
      torch::Tensor noise = torch::empty({E, 2});
      for (int i = 0; i < E * 2; ++i) noise.view({-1})[i] = nd(rng);
      torch::Tensor a, lp;
      {
        torch::NoGradGuard ng;
        a = out.mean + out.log_std.exp() * noise;
        lp = GaussianLogProb(a, out.mean, out.log_std);
      }
      torch::Tensor rew = torch::empty({E}), done = torch::zeros({E});
      for (int e = 0; e < E; ++e) {
        for (int k = 0; k < 2; ++k) pos[e * 2 + k] += 0.1f * std::clamp(a[e][k].item<float>(), -1.f, 1.f);
        const float dx = goal[e * 2] - pos[e * 2], dy = goal[e * 2 + 1] - pos[e * 2 + 1];
        rew[e] = -std::sqrt(dx * dx + dy * dy);
        rsum += rew[e].item<float>();
        if (++t[e] >= kEpisode) { done[e] = 1; reset(e); }
      }
      S.push_back(o); Aa.push_back(a); LP.push_back(lp); MU.push_back(out.mean); V.push_back(out.value);
      R.push_back(rew); D.push_back(done);
      log_std = out.log_std.detach().clone();
      o = obs();
    }
    const double mean_r = rsum / (E * T);
    if (it == 0) first_return = mean_r;
    if (it >= kUpdates - 5) tail_sum += mean_r;
    if (it == kUpdates - 1) last_return = tail_sum / 5;
    torch::Tensor lv;
    {
      torch::NoGradGuard ng;
      lv = policy->Evaluate(torch::Tensor(), o).value;
    }
    torch::Tensor ret, adv;
    ComputeGae(torch::stack(R), torch::stack(V), torch::stack(D), lv, 0.9f, 0.9f, &ret, &adv);
    RolloutBatch b;
    b.state = torch::cat(S);
    b.cloud = torch::zeros({E * T, 0, 6});
    b.actions = torch::cat(Aa);
    b.old_logp = torch::cat(LP);
    b.old_mean = torch::cat(MU);
    b.old_log_std = log_std;
    b.returns = ret.reshape({-1});
    b.advantages = adv.reshape({-1});
    PpoStats ps = PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU);
    if (it % 10 == 0 || it == kUpdates - 1)
      std::printf("ppo toy: update %d mean reward %.3f kl %.4f lr %.2e value loss %.3f\n", it, mean_r, ps.kl, ps.lr,
                  ps.value_loss);
  }
  // A random policy stays ~1 m from the goal (mean reward ~ -1); a policy
  // that heads for the goal gets there within ~10 of the 32 steps of an
  // episode (mean reward ~ -0.3 at best). Stated target: the mean reward of
  // the last 5 of 70 updates (72k samples) is above -0.5.
  EXPECT_LT(first_return, -0.8);
  EXPECT_GT(last_return, -0.5) << "first " << first_return;
}

// Lag correction. A batch whose logged behaviour log-probabilities are lower
// than this policy's by 0.5 nats, all of lag 1 (acted by an older policy):
// "behaviour" clips around that older policy, so the first step already has
// every ratio (e^0.5 = 1.65) outside [0.8, 1.2]; "decoupled" clips around the
// policy as it is at the call (no sample clipped before any step) and weights
// each sample by e^0.5. With lag 0 the two are the same update.
TEST(Ppo, DecoupledLagCorrectionClipsAroundTheProximalPolicy) {
  torch::manual_seed(2);
  const int64_t M = 32, A = 2;
  auto make_batch = [&](MlpPolicy& p, float lag) {
    RolloutBatch b;
    b.state = torch::randn({M, 3});
    b.cloud = torch::zeros({M, 0, 6});
    b.actions = torch::randn({M, A});
    torch::NoGradGuard ng;
    PolicyOut o = p.Evaluate(b.cloud, b.state);
    b.old_logp = GaussianLogProb(b.actions, o.mean, o.log_std) - 0.5;
    b.old_mean = o.mean.clone();
    b.old_log_std = o.log_std.clone();
    b.returns = torch::randn({M});
    b.advantages = torch::randn({M});
    b.policy_lag = torch::full({M}, lag);
    return b;
  };
  PpoConfig cfg;
  cfg.minibatches = 1;
  cfg.epochs = 1;
  cfg.micro_batch = 0;
  cfg.adaptive_kl = false;
  auto run = [&](const char* mode, float lag) {
    torch::manual_seed(5);
    auto policy = std::make_shared<MlpPolicy>(3, A);
    torch::manual_seed(6);
    RolloutBatch b = make_batch(*policy, lag);
    torch::optim::Adam opt(policy->parameters(), torch::optim::AdamOptions(1e-4));
    double lr = 1e-4;
    std::mt19937_64 rng(1);
    cfg.lag_correction = mode;
    return PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU);
  };
  std::map<std::string, PpoStats> out = {{"behaviour", run("behaviour", 1.f)}, {"decoupled", run("decoupled", 1.f)}};
  EXPECT_NEAR(out["behaviour"].clip_fraction, 1.0, 1e-9);
  EXPECT_NEAR(out["decoupled"].clip_fraction, 0.0, 1e-9);
  EXPECT_NEAR(out["decoupled"].behaviour_weight_min, std::exp(0.5), 1e-4);
  EXPECT_NEAR(out["decoupled"].behaviour_weight_max, std::exp(0.5), 1e-4);
  // Both report the ratio against the policy that acted.
  EXPECT_NEAR(out["decoupled"].first_ratio_dev_lagged, std::exp(0.5) - 1, 1e-4);
  EXPECT_NEAR(out["behaviour"].first_ratio_dev_lagged, std::exp(0.5) - 1, 1e-4);
  // Lag 0: the same update either way.
  std::map<std::string, PpoStats> same = {{"behaviour", run("behaviour", 0.f)}, {"decoupled", run("decoupled", 0.f)}};
  EXPECT_EQ(same["behaviour"].policy_loss, same["decoupled"].policy_loss);
  EXPECT_EQ(same["behaviour"].clip_fraction, same["decoupled"].clip_fraction);
}

// Scripted (behaviour-cloning) samples: a label far from the behaviour
// sample (whose PPO ratio would overflow) still gives a finite update, the
// scripted samples pull the mean toward their labels, and a non-finite
// gradient skips the step instead of poisoning the parameters.
TEST(Ppo, ScriptedSamplesCloneAndNonFiniteStepsAreSkipped) {
  torch::manual_seed(3);
  const int64_t M = 16, A = 2;
  auto policy = std::make_shared<MlpPolicy>(3, A);
  RolloutBatch b;
  b.state = torch::randn({M, 3});
  b.cloud = torch::zeros({M, 0, 6});
  b.actions = torch::full({M, A}, 0.5f);  // the labels
  {
    torch::NoGradGuard ng;
    PolicyOut o = policy->Evaluate(b.cloud, b.state);
    b.old_mean = o.mean.clone();
    b.old_log_std = o.log_std.clone();
  }
  b.old_logp = torch::full({M}, -500.f);  // the sampled action was very unlikely: exp(logp - old) = inf
  b.returns = torch::randn({M});
  b.advantages = torch::randn({M});
  b.scripted = torch::ones({M});
  PpoConfig cfg;
  cfg.minibatches = 1;
  cfg.epochs = 40;
  cfg.micro_batch = 0;
  torch::optim::Adam opt(policy->parameters(), torch::optim::AdamOptions(1e-2));
  double lr = 1e-2;
  std::mt19937_64 rng(1);
  auto error = [&] {
    torch::NoGradGuard ng;
    return (policy->Evaluate(b.cloud, b.state).mean - 0.5).pow(2).sum(-1).mean().item<double>();
  };
  const double before = error();
  PpoStats st = PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU);
  EXPECT_EQ(st.nonfinite_steps, 0);
  EXPECT_EQ(st.scripted_samples, M);
  EXPECT_TRUE(std::isfinite(st.bc_loss));
  EXPECT_EQ(lr, 1e-2);  // scripted samples do not steer the adaptive lr
  EXPECT_LT(error(), 0.1 * before);
  for (const auto& p : policy->parameters()) EXPECT_TRUE(torch::isfinite(p).all().item<bool>());

  std::vector<torch::Tensor> saved;
  for (const auto& p : policy->parameters()) saved.push_back(p.detach().clone());
  b.returns[3] = std::numeric_limits<float>::quiet_NaN();
  cfg.epochs = 1;
  st = PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU);
  EXPECT_EQ(st.nonfinite_steps, 1);
  size_t k = 0;
  for (const auto& p : policy->parameters()) EXPECT_TRUE(torch::equal(p, saved[k++]));
}

// The demonstration term alone (zero advantages, exact returns) pulls the
// policy mean toward the replayed labels.
TEST(Ppo, DemonstrationRowsAreCloned) {
  torch::manual_seed(8);
  const int64_t M = 16, D = 32, A = 2;
  auto policy = std::make_shared<MlpPolicy>(3, A);
  RolloutBatch b;
  b.state = torch::randn({M, 3});
  b.cloud = torch::zeros({M, 0, 6});
  b.actions = torch::randn({M, A});
  {
    torch::NoGradGuard ng;
    PolicyOut o = policy->Evaluate(b.cloud, b.state);
    b.old_logp = GaussianLogProb(b.actions, o.mean, o.log_std);
    b.old_mean = o.mean.clone();
    b.old_log_std = o.log_std.clone();
    b.returns = o.value.clone();
  }
  b.advantages = torch::zeros({M});
  torch::Tensor demo_state = torch::randn({D / 4, 3});
  b.demo_state = demo_state.repeat({4, 1});  // 8 distinct rows, each step sees all of them
  b.demo_cloud = torch::zeros({D, 0, 6});
  b.demo_label = torch::full({D, A}, 0.5f);
  b.demo_coef = 1.f;
  PpoConfig cfg;
  cfg.minibatches = 2;
  cfg.epochs = 2;
  cfg.adaptive_kl = false;
  cfg.normalize_advantages = false;
  torch::optim::Adam opt(policy->parameters(), torch::optim::AdamOptions(1e-2));
  double lr = 1e-2;
  std::mt19937_64 rng(1);
  auto error = [&] {
    torch::NoGradGuard ng;
    return (policy->Evaluate(b.cloud, demo_state).mean - 0.5).pow(2).sum(-1).mean().item<double>();
  };
  const double before = error();
  PpoStats st;
  for (int u = 0; u < 10; ++u) st = PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU);
  EXPECT_EQ(st.demo_samples, D);
  EXPECT_GT(st.demo_loss, 0);
  EXPECT_LT(error(), 0.2 * before);
}

// Data parallelism of the update (micro_batch_threads): sharing each
// minibatch's micro-batches, and the decoupled forward's chunks, among
// replicas changes nothing, bit for bit: the same parameters, the same
// statistics, with lagged, scripted and labelled samples in the batch.
TEST(Ppo, ReplicaThreadsGiveTheSameUpdateBitForBit) {
  ActorCriticConfig ac;
  ac.point_mlp = {16, 16};
  ac.pool_max_channels = 8;
  ac.global_mlp = {16, 16};
  ac.head_mlp = {32, 16};
  ac.action_dim = 3;
  const int64_t M = 48, P = 24, S = 5, A = 3;
  torch::manual_seed(11);
  RolloutBatch b;
  b.cloud = torch::randn({M, P, 6});
  b.state = torch::randn({M, S});
  b.actions = torch::randn({M, A});
  b.old_logp = torch::randn({M}) - 3;
  b.old_mean = torch::randn({M, A}) * 0.1;
  b.old_log_std = torch::full({A}, -0.5f);
  b.returns = torch::randn({M});
  b.advantages = torch::randn({M});
  b.policy_lag = (torch::rand({M}) > 0.5).to(torch::kFloat);
  b.scripted = (torch::rand({M}) > 0.8).to(torch::kFloat);
  b.labelled = 1 - b.scripted;
  b.labels = torch::randn({M, A});
  b.demo_cloud = torch::randn({28, P, 6});  // 7 rows per minibatch step: micro-batches of 5 and 2
  b.demo_state = torch::randn({28, S});
  b.demo_label = torch::randn({28, A});
  b.demo_coef = 0.7f;
  PpoConfig cfg;
  cfg.minibatches = 2;
  cfg.epochs = 2;
  cfg.micro_batch = 5;  // 24-sample minibatches: 5 micro-batches, the last of 4
  auto run = [&](int threads, std::vector<torch::Tensor>* params) {
    torch::manual_seed(12);
    auto policy = std::make_shared<ActorCriticImpl>(ac, P, S);
    std::vector<std::shared_ptr<ActorCriticImpl>> owned;
    std::vector<PolicyNet*> replicas;
    for (int i = 1; i < threads; ++i) {
      owned.push_back(std::make_shared<ActorCriticImpl>(ac, P, S));  // other initial values: overwritten
      replicas.push_back(owned.back().get());
    }
    torch::optim::Adam opt(policy->parameters(), torch::optim::AdamOptions(1e-3));
    double lr = 1e-3;
    std::mt19937_64 rng(3);
    PpoStats st;
    for (int u = 0; u < 3; ++u) st = PpoUpdate(cfg, *policy, opt, b, &lr, rng, torch::kCPU, 1.f, 0, 0.5f, replicas);
    for (const auto& p : policy->parameters()) params->push_back(p.detach().clone());
    return st;
  };
  std::vector<torch::Tensor> one, three;
  const PpoStats s1 = run(1, &one), s3 = run(3, &three);
  ASSERT_EQ(one.size(), three.size());
  for (size_t j = 0; j < one.size(); ++j) EXPECT_TRUE(torch::equal(one[j], three[j])) << "parameter " << j;
  EXPECT_EQ(s1.minibatch_steps, 4);
  EXPECT_EQ(s1.policy_loss, s3.policy_loss);
  EXPECT_EQ(s1.value_loss, s3.value_loss);
  EXPECT_EQ(s1.kl, s3.kl);
  EXPECT_EQ(s1.lr, s3.lr);
  EXPECT_EQ(s1.clip_fraction, s3.clip_fraction);
  EXPECT_EQ(s1.bc_loss, s3.bc_loss);
  EXPECT_EQ(s1.bc_aux_loss, s3.bc_aux_loss);
  EXPECT_EQ(s1.behaviour_weight_max, s3.behaviour_weight_max);
  EXPECT_EQ(s1.first_ratio_dev_lagged, s3.first_ratio_dev_lagged);
  EXPECT_EQ(s1.demo_loss, s3.demo_loss);
  EXPECT_EQ(s1.demo_samples, 28);
  EXPECT_GT(s1.bc_loss, 0);
  EXPECT_EQ(s1.helper_cpu_seconds, 0);
  EXPECT_GT(s3.helper_cpu_seconds, 0);
}

}  // namespace
}  // namespace e2eaff::learner
