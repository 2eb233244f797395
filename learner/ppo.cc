#include "learner/ppo.h"

#include <time.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <cmath>
#include <numeric>

namespace e2eaff::learner {

void ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values, const torch::Tensor& dones,
                const torch::Tensor& last_values, float gamma, float lambda, torch::Tensor* returns,
                torch::Tensor* advantages) {
  torch::Tensor r = rewards.to(torch::kCPU).contiguous(), v = values.to(torch::kCPU).contiguous();
  torch::Tensor d = dones.to(torch::kCPU).contiguous(), lv = last_values.to(torch::kCPU).contiguous();
  const int64_t T = r.size(0), E = r.size(1);
  torch::Tensor adv = torch::zeros({T, E});
  const float* rp = r.data_ptr<float>();
  const float* vp = v.data_ptr<float>();
  const float* dp = d.data_ptr<float>();
  const float* lp = lv.data_ptr<float>();
  float* ap = adv.data_ptr<float>();
  for (int64_t e = 0; e < E; ++e) {
    float next_v = lp[e], next_a = 0.f;
    for (int64_t t = T - 1; t >= 0; --t) {
      const float nd = 1.f - dp[t * E + e];
      const float delta = rp[t * E + e] + gamma * next_v * nd - vp[t * E + e];
      next_a = delta + gamma * lambda * nd * next_a;
      ap[t * E + e] = next_a;
      next_v = vp[t * E + e];
    }
  }
  *advantages = adv;
  *returns = adv + v;
}

torch::Tensor GaussianLogProb(const torch::Tensor& a, const torch::Tensor& mean, const torch::Tensor& log_std) {
  const double kHalfLog2Pi = 0.5 * std::log(2.0 * M_PI);
  torch::Tensor z = (a - mean) * torch::exp(-log_std);
  return (-0.5 * z.pow(2) - log_std - kHalfLog2Pi).sum(-1);
}

float GaussianLogProbRow(const float* a, const float* mean, const float* log_std, int64_t n) {
  const float kHalfLog2Pi = static_cast<float>(0.5 * std::log(2.0 * M_PI));
  float sum = 0.f;
  for (int64_t j = 0; j < n; ++j) {
    const float z = (a[j] - mean[j]) * std::exp(-log_std[j]);
    sum += -0.5f * z * z - log_std[j] - kHalfLog2Pi;
  }
  return sum;
}

namespace {

double ThreadCpuNow() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Runs fn(worker, item) for every item in [0, n) on `workers` threads, the
// caller being worker 0. Items go out in order from one counter, so which
// worker runs which item depends on timing: callers make their results
// independent of that. The first exception of any worker is rethrown here.
// Returns the CPU seconds of the helper threads (the caller's are its own).
template <typename F>
double ForEachItem(int workers, int64_t n, const F& fn) {
  std::atomic<int64_t> next{0};
  std::mutex mu;
  std::exception_ptr error;
  double helper_cpu = 0;
  // A new thread would start with OpenMP's default team (all cores): give
  // it the caller's intra-op thread count.
  const int intra_op = torch::get_num_threads();
  auto loop = [&](int w) {
    try {
      if (w > 0) torch::set_num_threads(intra_op);
      for (int64_t i; (i = next.fetch_add(1)) < n;) fn(w, i);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!error) error = std::current_exception();
      next = n;
    }
  };
  std::vector<std::thread> helpers;
  helpers.reserve(static_cast<size_t>(std::max(0, workers - 1)));
  for (int w = 1; w < workers && w < n; ++w) {
    try {
      helpers.emplace_back([&, w] {
        const double cpu0 = ThreadCpuNow();
        loop(w);
        std::lock_guard<std::mutex> lock(mu);
        helper_cpu += ThreadCpuNow() - cpu0;
      });
    } catch (...) {
      break;  // no more threads to be had: the ones running share the items
    }
  }
  loop(0);
  for (std::thread& t : helpers) t.join();
  if (error) std::rethrow_exception(error);
  return helper_cpu;
}

// Gives every replica the policy's parameters, buffers and train/eval mode.
void SyncReplicas(PolicyNet& policy, const std::vector<PolicyNet*>& replicas) {
  torch::NoGradGuard ng;
  const std::vector<torch::Tensor> src = policy.parameters(), src_buf = policy.buffers();
  for (PolicyNet* r : replicas) {
    const std::vector<torch::Tensor> dst = r->parameters(), dst_buf = r->buffers();
    TORCH_CHECK(dst.size() == src.size() && dst_buf.size() == src_buf.size(),
                "PpoUpdate: a replica's parameters differ from the policy's");
    for (size_t j = 0; j < src.size(); ++j) {
      TORCH_CHECK(dst[j].sizes() == src[j].sizes(), "PpoUpdate: a replica's parameter ", j, " has another shape");
      dst[j].copy_(src[j]);
      dst[j].mutable_grad() = torch::Tensor();  // nothing left over from an item that failed
    }
    for (size_t j = 0; j < src_buf.size(); ++j) dst_buf[j].copy_(src_buf[j]);
    r->train(policy.is_training());
  }
}

// One micro-batch's share of a minibatch step (losses already weighted by
// the micro-batch's share of the minibatch).
struct MicroOut {
  double surr = 0, vloss = 0, ent = 0, kl = 0, clipfrac = 0, bc = 0, aux = 0, demo = 0;
  bool has_bc = false, has_aux = false, is_demo = false;
  double dev_current = -1, dev_lagged = -1;
  std::vector<torch::Tensor> grads;  // taken off a net in the parallel path
};

}  // namespace

PpoStats PpoUpdate(const PpoConfig& config, PolicyNet& policy, torch::optim::Adam& optimizer, RolloutBatch b,
                   double* lr, std::mt19937_64& rng, const torch::Device& device, float bc_coef,
                   int epochs_override, float bc_aux_coef, const std::vector<PolicyNet*>& replicas) {
  PpoStats stats;
  for (torch::Tensor* t : {&b.cloud, &b.state, &b.actions, &b.old_logp, &b.old_mean, &b.old_log_std, &b.returns,
                           &b.advantages})
    *t = t->detach();
  const bool per_sample_std = b.old_log_std.dim() == 2;
  const bool has_lag = b.policy_lag.defined() && b.policy_lag.numel() == b.state.size(0);
  const int64_t M = b.state.size(0);
  // Scripted (behaviour-cloning) samples: `rl` masks the others, which alone
  // set the advantage statistics, the KL of the adaptive lr and the clip fraction.
  const bool has_bc = b.scripted.defined() && b.scripted.numel() == M && (b.scripted > 0.5).any().item<bool>();
  torch::Tensor rl = has_bc ? (b.scripted <= 0.5).to(torch::kFloat) : torch::Tensor();
  if (has_bc) stats.scripted_samples = (b.scripted > 0.5).sum().item<int64_t>();
  const bool has_aux = bc_aux_coef > 0 && b.labelled.defined() && b.labelled.numel() == M &&
                       b.labels.defined() && b.labels.size(0) == M && (b.labelled > 0.5).any().item<bool>();
  if (has_aux) stats.labelled_samples = (b.labelled > 0.5).sum().item<int64_t>();
  if (config.normalize_advantages && M > 1) {
    if (!has_bc) {
      b.advantages = (b.advantages - b.advantages.mean()) / (b.advantages.std() + 1e-8);
    } else if (M - stats.scripted_samples > 1) {
      const torch::Tensor n = rl.sum();
      const torch::Tensor mean = (b.advantages * rl).sum() / n;
      const torch::Tensor var = ((b.advantages - mean).pow(2) * rl).sum() / (n - 1);
      b.advantages = (b.advantages - mean) / (var.sqrt() + 1e-8);
    }
  }
  const int epochs = epochs_override > 0 ? epochs_override : config.epochs;
  double bc_sum = 0, aux_sum = 0;
  int bc_steps = 0, aux_steps = 0;
  const int64_t mb = std::max<int64_t>(1, M / config.minibatches);
  std::vector<int64_t> perm(M);
  policy.train();
  const int workers = 1 + static_cast<int>(replicas.size());
  auto net_of = [&](int w) -> PolicyNet& { return w == 0 ? policy : *replicas[w - 1]; };
  if (workers > 1) SyncReplicas(policy, replicas);
  // Decoupled lag correction: lagged samples are clipped around this policy
  // as it is now (the proximal policy) and weighted by proximal / behaviour
  // probability; samples of lag 0 keep their stored values (weight 1).
  torch::Tensor behaviour_w;  // [M], defined only when some sample is lagged
  if (config.lag_correction == "decoupled" && has_lag && (b.policy_lag > 0).any().item<bool>()) {
    const int64_t chunk = config.micro_batch > 0 ? config.micro_batch : M;
    const int64_t chunks = (M + chunk - 1) / chunk;
    std::vector<torch::Tensor> lps(chunks), means(chunks), stds(chunks);
    stats.helper_cpu_seconds += ForEachItem(workers, chunks, [&](int w, int64_t c) {
      torch::NoGradGuard ng;
      const int64_t i = c * chunk, n = std::min(chunk, M - i);
      PolicyOut o = net_of(w).Evaluate(b.cloud.narrow(0, i, n).to(device), b.state.narrow(0, i, n).to(device));
      lps[c] = GaussianLogProb(b.actions.narrow(0, i, n).to(device), o.mean, o.log_std).to(torch::kCPU);
      means[c] = o.mean.to(torch::kCPU);
      stds[c] = o.log_std.detach().to(torch::kCPU);
    });
    const torch::Tensor prox_logp = torch::cat(lps), prox_mean = torch::cat(means), ls = stds.back();
    const torch::Tensor lagged = (b.policy_lag > 0).to(torch::kCPU);
    const torch::Tensor old_logp = b.old_logp.to(torch::kCPU);
    behaviour_w = torch::where(lagged, torch::exp(prox_logp - old_logp), torch::ones_like(old_logp));
    b.old_logp = torch::where(lagged, prox_logp, old_logp);
    b.old_mean = torch::where(lagged.unsqueeze(1), prox_mean, b.old_mean.to(torch::kCPU));
    const torch::Tensor old_ls = per_sample_std ? b.old_log_std.to(torch::kCPU)
                                                : b.old_log_std.to(torch::kCPU).unsqueeze(0).expand({M, ls.size(0)});
    b.old_log_std = torch::where(lagged.unsqueeze(1), ls.unsqueeze(0).expand({M, ls.size(0)}), old_ls).contiguous();
    stats.behaviour_weight_max = behaviour_w.max().item<double>();
    stats.behaviour_weight_min = behaviour_w.min().item<double>();
  }
  const bool per_sample_old_std = b.old_log_std.dim() == 2;
  const int64_t demo_per_step = b.demo_coef > 0 && b.demo_state.defined()
                                    ? b.demo_state.size(0) / std::max<int64_t>(1, int64_t{epochs} * config.minibatches)
                                    : 0;
  // The behaviour-cloning term on demonstration rows [r0, r0 + n) of the
  // step's d rows: share = n / d.
  auto run_demo = [&](PolicyNet& net, int64_t r0, int64_t n, double share, MicroOut* o) {
    PolicyOut out = net.Evaluate(b.demo_cloud.narrow(0, r0, n).to(device), b.demo_state.narrow(0, r0, n).to(device));
    torch::Tensor se = (out.mean - b.demo_label.narrow(0, r0, n).to(device)).pow(2).sum(-1).mean();
    (se * (b.demo_coef * share)).backward();
    o->demo = se.item<double>() * share;
    o->is_demo = true;
  };

  // Forward, losses and backward of one micro-batch (rows `sub` of the
  // batch) on `net`; its gradients accumulate in net's parameters.
  auto run_micro = [&](PolicyNet& net, const torch::Tensor& sub, double share, bool first_minibatch, MicroOut* o) {
    auto sel = [&](const torch::Tensor& t) { return t.index_select(0, sub).to(device); };
    torch::Tensor cloud = sel(b.cloud), state = sel(b.state), act = sel(b.actions);
    torch::Tensor old_logp = sel(b.old_logp), old_mean = sel(b.old_mean);
    torch::Tensor ret = sel(b.returns), adv = sel(b.advantages);
    torch::Tensor old_ls = per_sample_old_std ? sel(b.old_log_std) : b.old_log_std.to(device);
    PolicyOut out = net.Evaluate(cloud, state);
    torch::Tensor logp = GaussianLogProb(act, out.mean, out.log_std);
    // A scripted sample's action is the script's label, not what the
    // behaviour policy sampled: its ratio would be meaningless (and may
    // overflow, and an inf in the unselected branch of the torch::where
    // below turns its zero gradient into NaN). It gets ratio 1.
    const torch::Tensor sc = has_bc ? sel(b.scripted) > 0.5 : torch::Tensor();
    if (has_bc) logp = torch::where(sc, old_logp, logp);
    torch::Tensor ratio = torch::exp(logp - old_logp);
    torch::Tensor clipped = torch::min(ratio * adv, torch::clamp(ratio, 1 - config.clip, 1 + config.clip) * adv);
    const torch::Tensor w = behaviour_w.defined() ? sel(behaviour_w) : torch::Tensor();
    torch::Tensor per_sample = -(w.defined() ? w * clipped : clipped);
    torch::Tensor rl_mb;  // defined when the batch has scripted samples: 1 = a PPO sample
    if (has_bc) {
      rl_mb = sel(rl);
      const torch::Tensor se = (out.mean - act).pow(2).sum(-1);
      per_sample = torch::where(sc, bc_coef * se, per_sample);
      const double nsc = sc.sum().item<double>();
      if (nsc > 0) {
        o->bc = (se.detach() * sc).sum().item<double>() / nsc * share;
        o->has_bc = true;
      }
    }
    if (has_aux) {
      const torch::Tensor lm = sel(b.labelled);
      const torch::Tensor se = (out.mean - sel(b.labels)).pow(2).sum(-1);
      per_sample = per_sample + bc_aux_coef * lm * se;
      const double nl = lm.sum().item<double>();
      if (nl > 0) {
        o->aux = (se.detach() * lm).sum().item<double>() / nl * share;
        o->has_aux = true;
      }
    }
    torch::Tensor surr = per_sample.mean();
    // In the critic's own units: with ActorCriticConfig::value_norm the
    // batch's returns come normalised (Trainer) and value_raw is normalised.
    torch::Tensor vloss = (ret - (out.value_raw.defined() ? out.value_raw : out.value)).pow(2).mean();
    const double kHalfLog2PiE = 0.5 + 0.5 * std::log(2.0 * M_PI);
    torch::Tensor entropy = (out.log_std + kHalfLog2PiE).sum();
    torch::Tensor loss = b.critic_only ? config.value_coef * vloss * share
                                       : (surr + config.value_coef * vloss) * share - config.entropy_coef * entropy * share;
    {
      torch::NoGradGuard ng;
      torch::Tensor ls = out.log_std.detach();
      torch::Tensor k_t = (ls - old_ls + (torch::exp(2 * old_ls) + (old_mean - out.mean.detach()).pow(2)) /
                                             (2 * torch::exp(2 * ls)) - 0.5)
                              .sum(-1);
      // Scripted samples do not steer the lr: a minibatch of only those has KL 0 (lr unchanged).
      auto masked_mean = [&](const torch::Tensor& v) {
        if (!rl_mb.defined()) return v.mean().item<double>();
        const double n = rl_mb.sum().item<double>();
        return n > 0 ? torch::where(rl_mb > 0.5, v, torch::zeros_like(v)).sum().item<double>() / n : 0.0;
      };
      o->kl = masked_mean(k_t) * share;
      if (first_minibatch && has_lag) {
        // Against the policy that acted: ratio x (proximal / behaviour).
        torch::Tensor dev = ((w.defined() ? ratio.detach() * w : ratio.detach()) - 1).abs().to(torch::kCPU);
        torch::Tensor lag = b.policy_lag.index_select(0, sub.to(b.policy_lag.device())).to(torch::kCPU);
        for (auto [mask, out] : {std::pair{lag == 0, &o->dev_current}, std::pair{lag > 0, &o->dev_lagged}}) {
          if (mask.any().item<bool>()) *out = dev.masked_select(mask).max().item<double>();
        }
      }
      o->clipfrac = masked_mean(((ratio.detach() - 1).abs() > config.clip).to(torch::kFloat)) * share;
    }
    loss.backward();
    o->surr = surr.item<double>() * share;
    o->vloss = vloss.item<double>() * share;
    o->ent = entropy.item<double>();
  };

  for (int ep = 0; ep < epochs; ++ep) {
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    torch::Tensor ptensor = torch::from_blob(perm.data(), {M}, torch::kLong).clone();
    for (int k = 0; k < config.minibatches; ++k) {
      const int64_t begin = k * mb;
      const int64_t len = (k == config.minibatches - 1) ? M - begin : mb;
      if (len <= 0) continue;
      torch::Tensor idx = ptensor.narrow(0, begin, len);
      // Gradient accumulation over micro-batches (same math as one pass over
      // the minibatch; only the float summation order differs). Losses are
      // weighted by the micro-batch's share of the minibatch.
      const int64_t micro = config.micro_batch > 0 ? std::min<int64_t>(config.micro_batch, len) : len;
      const int64_t n_micro = (len + micro - 1) / micro;
      const int64_t demo_micro = std::min<int64_t>(micro, std::max<int64_t>(demo_per_step, 1));
      const int64_t n_demo = demo_per_step > 0 ? (demo_per_step + demo_micro - 1) / demo_micro : 0;
      const int64_t demo_begin = (int64_t{ep} * config.minibatches + k) * demo_per_step;
      std::vector<MicroOut> outs(n_micro + n_demo);
      auto micro_item = [&](int w, int64_t i) {
        if (i >= n_micro) {  // a demonstration micro-batch
          const int64_t r0 = (i - n_micro) * demo_micro, n = std::min(demo_micro, demo_per_step - r0);
          run_demo(net_of(w), demo_begin + r0, n, static_cast<double>(n) / demo_per_step, &outs[i]);
          return;
        }
        const int64_t m0 = i * micro, n = std::min(micro, len - m0);
        run_micro(net_of(w), idx.narrow(0, m0, n), static_cast<double>(n) / len, ep == 0 && k == 0, &outs[i]);
      };
      const int64_t n_items = n_micro + n_demo;
      optimizer.zero_grad();
      if (workers == 1 || n_items == 1) {
        for (int64_t i = 0; i < n_items; ++i) micro_item(0, i);
      } else {
        // Each micro-batch's gradients are taken off the net that computed
        // them and summed in micro-batch order: the same additions, in the
        // same order, as accumulating them one after another in one net.
        SyncReplicas(policy, replicas);
        std::vector<bool> had_grad;
        for (const torch::Tensor& p : policy.parameters()) had_grad.push_back(p.grad().defined());
        stats.helper_cpu_seconds += ForEachItem(workers, n_items, [&](int w, int64_t i) {
          micro_item(w, i);
          for (torch::Tensor& p : net_of(w).parameters()) {
            outs[i].grads.push_back(p.grad());
            p.mutable_grad() = torch::Tensor();
          }
        });
        torch::NoGradGuard ng;
        std::vector<torch::Tensor> params = policy.parameters();
        for (size_t j = 0; j < params.size(); ++j) {
          // No micro-batch reached it: as one thread would leave it, the
          // zeroed gradient of zero_grad() if it had one, else none.
          torch::Tensor sum = had_grad[j] ? torch::zeros_like(params[j]) : torch::Tensor();
          bool first = true;
          for (const MicroOut& o : outs) {
            const torch::Tensor& g = o.grads[j];
            if (!g.defined()) continue;
            if (first) sum = g;
            else sum.add_(g);
            first = false;
          }
          params[j].mutable_grad() = sum;
        }
      }
      double kl = 0, surr_sum = 0, v_sum = 0, clipfrac = 0, bc = 0, aux = 0, demo = 0;
      bool mb_bc = false, mb_aux = false;
      for (const MicroOut& o : outs) {
        if (o.is_demo) {
          demo += o.demo;
          continue;
        }
        kl += o.kl; surr_sum += o.surr; v_sum += o.vloss; clipfrac += o.clipfrac;
        bc += o.bc; aux += o.aux;
        mb_bc |= o.has_bc; mb_aux |= o.has_aux;
        stats.first_ratio_dev_current = std::max(stats.first_ratio_dev_current, o.dev_current);
        stats.first_ratio_dev_lagged = std::max(stats.first_ratio_dev_lagged, o.dev_lagged);
      }
      const double ent = outs[n_micro - 1].ent;
      // Adaptive lr from this minibatch's KL, applied to this step.
      if (config.adaptive_kl) {
        if (kl > config.kl_high) *lr = std::max(config.lr_min, *lr / config.lr_factor);
        else if (kl < config.kl_low && kl > 0.0) *lr = std::min(config.lr_max, *lr * config.lr_factor);
        for (auto& g : optimizer.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(*lr);
      }
      if (b.critic_only) {
        for (auto& kv : policy.named_parameters())
          if (kv.key().rfind("critic", 0) != 0) kv.value().mutable_grad() = torch::Tensor();  // Adam skips it
      }
      const double grad_norm = torch::nn::utils::clip_grad_norm_(policy.parameters(), config.max_grad_norm);
      if (!std::isfinite(grad_norm)) {
        // A non-finite gradient would poison every parameter through Adam's
        // moments: the step is skipped and counted instead.
        optimizer.zero_grad();
        stats.nonfinite_steps++;
        continue;
      }
      optimizer.step();
      stats.policy_loss += surr_sum;
      stats.value_loss += v_sum;
      stats.entropy += ent;
      stats.kl += kl;
      stats.clip_fraction += clipfrac;
      stats.minibatch_steps++;
      if (mb_bc) bc_sum += bc, bc_steps++;
      if (mb_aux) aux_sum += aux, aux_steps++;
      if (n_demo > 0) stats.demo_loss += demo, stats.demo_samples += demo_per_step;
    }
  }
  if (stats.minibatch_steps > 0) {
    const double n = stats.minibatch_steps;
    stats.policy_loss /= n; stats.value_loss /= n; stats.entropy /= n; stats.kl /= n; stats.clip_fraction /= n;
  }
  stats.lr = *lr;
  stats.bc_loss = bc_steps ? bc_sum / bc_steps : 0;
  stats.bc_aux_loss = aux_steps ? aux_sum / aux_steps : 0;
  if (stats.minibatch_steps > 0) stats.demo_loss /= stats.minibatch_steps;
  return stats;
}

}  // namespace e2eaff::learner
