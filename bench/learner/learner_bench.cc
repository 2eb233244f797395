// Learner throughput: acting (policy forward over a batch; and the full
// Trainer::Act with observation assembly), PPO update per sample, CP forward
// over 44 objects, CP update (one minibatch of 22 objects), each as FLOP/s
// and as a share of this machine's dense FP32 matmul rate measured in the
// same run. FLOPs are matmul FLOPs only (2*m*n*k), counted from the layer
// shapes; backward = weight grads + input grads (none for the first layer,
// whose input needs no grad).
//
// Usage: learner_bench [--config configs/learner_method.json] [--threads 2]
//                      [--envs 88] [--minibatch 176] [--objects 44]
//                      [--cp_batch 22] [--reps 3] [--retain_heap 1] [--micro_batch N]
//                      [--ppo_update_only 1] [--profile_cp SECONDS] [--profile_ppo SECONDS]
// --profile_cp / --profile_ppo run only the CP forward over --cp_batch
// clouds / the whole PpoUpdate at the config's settings on one thread, in a
// loop for that long (for perf record), then exit.
// --retain_heap 0 leaves glibc's malloc as it starts (freed large blocks go
// back to the kernel) until the last item, which creates a Trainer: it
// measures what learner::RetainFreedHeapMemory is worth.
#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include <torch/torch.h>

#include "learner/config.h"
#include "learner/networks.h"
#include "learner/point_mlp_pool.h"
#include "learner/point_ops.h"
#include "learner/ppo.h"
#include "learner/trainer.h"
#include "tests/learner/toy_env.h"

using namespace e2eaff::learner;
using Clock = std::chrono::steady_clock;

namespace {

double Now() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

template <typename F>
double BestOf(int reps, F f) {
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const double t0 = Now();
    f();
    best = std::min(best, Now() - t0);
  }
  return best;
}

double MatmulRate(int n, int reps) {
  torch::Tensor a = torch::randn({n, n}), b = torch::randn({n, n});
  torch::mm(a, b);
  const double t = BestOf(reps, [&] { torch::mm(a, b); });
  return 2.0 * n * n * n / t;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path = "configs/learner_method.json";
  int threads = 2, envs = 88, minibatch = 176, objects = 44, cp_batch = 22, reps = 3, micro_batch = -1;
  bool retain_heap = true, ppo_update_only = false;  // the latter: for perf record
  double profile_cp_s = 0, profile_ppo_s = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--config") config_path = v;
    else if (k == "--threads") threads = std::atoi(v);
    else if (k == "--envs") envs = std::atoi(v);
    else if (k == "--minibatch") minibatch = std::atoi(v);
    else if (k == "--objects") objects = std::atoi(v);
    else if (k == "--cp_batch") cp_batch = std::atoi(v);
    else if (k == "--reps") reps = std::atoi(v);
    else if (k == "--micro_batch") micro_batch = std::atoi(v);
    else if (k == "--ppo_update_only") ppo_update_only = std::atoi(v) != 0;
    else if (k == "--profile_cp") profile_cp_s = std::atof(v);
    else if (k == "--profile_ppo") profile_ppo_s = std::atof(v);
    else if (k == "--retain_heap") retain_heap = std::atoi(v) != 0;
    else { std::fprintf(stderr, "unknown flag %s\n", k.c_str()); return 2; }
  }
  std::ifstream in(config_path);
  if (!in) { std::fprintf(stderr, "cannot open %s\n", config_path.c_str()); return 2; }
  auto cfg_or = LearnerConfig::FromJson(nlohmann::json::parse(in));
  if (!cfg_or.ok()) { std::fprintf(stderr, "%s\n", std::string(cfg_or.status().message()).c_str()); return 2; }
  LearnerConfig cfg = *cfg_or;
  cfg.threads = threads;
  if (micro_batch >= 0) cfg.ppo.micro_batch = micro_batch;
  if (retain_heap) RetainFreedHeapMemory();  // as the trainer does: the matmul rate is then not a page-fault rate
  std::printf("heap: freed memory %s\n", retain_heap ? "retained (as in the trainer)" : "returned to the kernel (glibc default)");
  torch::set_num_threads(threads);
  torch::manual_seed(1);
  const int N = cfg.observation.object_points;
  const int P = N + 2 * cfg.observation.finger_points;
  const int S = cfg.PolicyStateDim();
  std::printf("config %s: %d object + %d finger points, backbone %d wide, threads %d\n", config_path.c_str(), N,
              2 * cfg.observation.finger_points, cfg.actor_critic.point_mlp.back(), threads);

  if (profile_cp_s > 0) {
    torch::NoGradGuard ng;
    ContactPredictor cp(cfg.contact_predictor);
    cp->eval();
    torch::Tensor pts = torch::cat({torch::rand({cp_batch, N, 3}), (torch::rand({cp_batch, N, 1}) > 0.5).to(torch::kFloat)}, -1);
    const double t0 = Now();
    int64_t n = 0;
    for (; Now() - t0 < profile_cp_s; ++n) cp->forward(pts);
    std::printf("cp forward over %d clouds: %lld passes, %.4f s each\n", cp_batch, static_cast<long long>(n), (Now() - t0) / n);
    return 0;
  }
  if (profile_ppo_s > 0) ppo_update_only = true;
  double peak = 0;
  for (int n : profile_ppo_s > 0 ? std::vector<int>{} : std::vector<int>{1024, 2048}) {
    const double r = MatmulRate(n, reps);
    std::printf("dense fp32 matmul n=%d: %.1f GFLOP/s\n", n, r / 1e9);
    peak = std::max(peak, r);
  }
  // The machine is shared: the matmul rate is re-measured right after each
  // item and the share is taken against the better of that and the start.
  auto report = [&](const char* what, double flops, double seconds, const char* unit, double units) {
    const double ref = std::max(peak, MatmulRate(1024, reps));
    std::printf("%-36s %8.4f s  %10.1f %s/s  %7.1f GFLOP/s  %5.1f %% of matmul (%.1f)\n", what, seconds,
                units / seconds, unit, flops / seconds / 1e9, 100.0 * flops / seconds / ref, ref / 1e9);
    peak = MatmulRate(1024, reps);
  };

  // --- acting: policy forward over a batch of envs ---
  ActorCritic ac(cfg.actor_critic, P, S);
  const double fwd = ac->ForwardFlopsPerSample();
  const double first_layer = 2.0 * P * 9 * cfg.actor_critic.point_mlp[0];
  if (!ppo_update_only) {
    torch::NoGradGuard ng;
    ac->eval();
    torch::Tensor cloud = torch::randn({envs, P, 6}), state = torch::randn({envs, S});
    ac->Evaluate(cloud, state);
    const double t = BestOf(reps, [&] { ac->Evaluate(cloud, state); });
    report("act: policy forward", fwd * envs, t, "env", envs);
    for (int chunk : {4, 8, 16}) {
      if (chunk >= envs) break;
      const double tc = BestOf(reps, [&] {
        for (int b = 0; b < envs; b += chunk)
          ac->Evaluate(cloud.narrow(0, b, std::min(chunk, envs - b)), state.narrow(0, b, std::min(chunk, envs - b)));
      });
      const std::string name = "act: policy forward, chunks of " + std::to_string(chunk);
      report(name.c_str(), fwd * envs, tc, "env", envs);
    }
    // Where the time goes: the two point-MLP GEMMs alone at the same shapes.
    const int64_t M = static_cast<int64_t>(envs) * P;
    const int w0 = cfg.actor_critic.point_mlp[0], w1 = cfg.actor_critic.point_mlp.back();
    torch::Tensor x9 = torch::randn({M, 9}), W0 = torch::randn({w0, 9}), h0 = torch::randn({M, w0});
    torch::Tensor W1 = torch::randn({w1, w0}), b0 = torch::randn({w0}), b1 = torch::randn({w1});
    const double t0 = BestOf(reps, [&] { torch::addmm(b0, x9, W0.t()); });
    const double t1 = BestOf(reps, [&] { torch::addmm(b1, h0, W1.t()); });
    const double tr = BestOf(reps, [&] { torch::relu_(h0); });
    std::printf("  breakdown: layer 9->%d %.4f s (%.1f GFLOP/s), layer %d->%d %.4f s (%.1f GFLOP/s), one relu pass %.4f s\n",
                w0, t0, 2.0 * M * 9 * w0 / t0 / 1e9, w0, w1, t1, 2.0 * M * w0 * w1 / t1 / 1e9, tr);
  }
  // --- pooling over the points, forward + backward, at a PPO micro-batch's shape ---
  if (!ppo_update_only) {
    const int64_t mb = std::max<int64_t>(1, cfg.ppo.micro_batch), C = cfg.actor_critic.point_mlp.back();
    const int64_t cm = std::min<int64_t>(cfg.actor_critic.pool_max_channels, C);
    torch::Tensor h = torch::randn({mb, P, C}).requires_grad_(true);
    torch::Tensor w = torch::randn({mb, C});
    auto pass = [&](bool fused) {
      torch::Tensor y = fused ? MaxMeanPool(h, cm) : MaxMeanPoolTensor(h, cm);
      (y * w).sum().backward();
      h.mutable_grad().reset();
    };
    pass(true);
    pass(false);
    const double tf = BestOf(reps * 5, [&] { pass(true); });
    const double tt = BestOf(reps * 5, [&] { pass(false); });
    std::printf("pool: max+mean over %d points x %lld channels, %lld samples, fwd+bwd: fused %.5f s, tensor ops %.5f s (%.2fx)\n",
                P, static_cast<long long>(C), static_cast<long long>(mb), tf, tt, tt / tf);
  }
  // --- the point backbone + pooling, fused vs the module ops, fwd + bwd at
  // a PPO micro-batch's shape (alternating, best of reps x 5 each) ---
  if (!ppo_update_only) {
    const int64_t mb = std::max<int64_t>(1, cfg.ppo.micro_batch);
    const int64_t cm = std::min<int64_t>(cfg.actor_critic.pool_max_channels, cfg.actor_critic.point_mlp.back());
    torch::Tensor x = torch::randn({mb, P, 9});
    std::vector<torch::Tensor> w, b;
    int64_t c = 9;
    for (int wd : cfg.actor_critic.point_mlp) {
      w.push_back((torch::randn({wd, c}) * 0.3).requires_grad_(true));
      b.push_back((torch::randn({wd}) * 0.1).requires_grad_(true));
      c = wd;
    }
    torch::Tensor g = torch::randn({mb, c});
    auto pass = [&](bool fused) {
      torch::Tensor y;
      if (fused) {
        y = PointMlpMaxMeanPool(x, w, b, cm);
      } else {
        torch::Tensor h = x.view({-1, 9});
        for (size_t i = 0; i < w.size(); ++i) {
          h = torch::addmm(b[i], h, w[i].t());
          h = torch::relu_(h);
        }
        y = MaxMeanPool(h.view({mb, P, -1}), cm);
      }
      (y * g).sum().backward();
      for (auto& t : w) t.mutable_grad().reset();
      for (auto& t : b) t.mutable_grad().reset();
    };
    double best[2] = {1e30, 1e30};
    for (int r = 0; r < reps * 5 + 1; ++r) {
      for (int fused : {0, 1}) {
        const double t0 = Now();
        pass(fused != 0);
        if (r > 0) best[fused] = std::min(best[fused], Now() - t0);
      }
    }
    std::printf("backbone: %d-layer point MLP + pool over %d points, %lld samples, fwd+bwd: fused %.5f s, module ops %.5f s (%.2fx)\n",
                static_cast<int>(w.size()), P, static_cast<long long>(mb), best[1], best[0], best[0] / best[1]);
    // The fused node's chunk size (rows per chunk), at 64 samples: the same
    // work in chunks of 1, 2, 4, ... samples, alternating, best of reps x 5.
    torch::Tensor x64 = torch::randn({64, P, 9}), g64 = torch::randn({64, c});
    std::vector<int64_t> chunks;
    for (int64_t k = 1; k <= 64; k *= 2) chunks.push_back(k * P);
    std::vector<double> tbest(chunks.size(), 1e30);
    for (int r = 0; r < reps * 5 + 1; ++r) {
      for (size_t j = 0; j < chunks.size(); ++j) {
        const double t0 = Now();
        (PointMlpMaxMeanPool(x64, w, b, cm, chunks[j]) * g64).sum().backward();
        for (auto& t : w) t.mutable_grad().reset();
        for (auto& t : b) t.mutable_grad().reset();
        if (r > 0) tbest[j] = std::min(tbest[j], Now() - t0);
      }
    }
    std::printf("backbone chunks, 64 samples fwd+bwd (samples per chunk: s):");
    for (size_t j = 0; j < chunks.size(); ++j)
      std::printf(" %lld: %.5f", static_cast<long long>(chunks[j] / P), tbest[j]);
    std::printf(" (default %lld rows)\n", static_cast<long long>(kPointMlpChunkRows));
  }
  // --- PPO update: one minibatch forward + backward + Adam step ---
  if (!ppo_update_only) {
    torch::optim::Adam opt(ac->parameters(), torch::optim::AdamOptions(3e-4));
    ac->train();
    torch::Tensor cloud = torch::randn({minibatch, P, 6}), state = torch::randn({minibatch, S});
    torch::Tensor act = torch::randn({minibatch, 11});
    auto step = [&](int micro) {
      if (micro <= 0) micro = minibatch;
      opt.zero_grad();
      for (int m0 = 0; m0 < minibatch; m0 += micro) {
        const int n = std::min(micro, minibatch - m0);
        PolicyOut o = ac->Evaluate(cloud.narrow(0, m0, n), state.narrow(0, m0, n));
        torch::Tensor a = act.narrow(0, m0, n);
        torch::Tensor loss = (-GaussianLogProb(a, o.mean, o.log_std).mean() + o.value.pow(2).mean()) *
                             (static_cast<double>(n) / minibatch);
        loss.backward();
      }
      torch::nn::utils::clip_grad_norm_(ac->parameters(), 1.0);
      opt.step();
    };
    for (int micro : {0, 8, 16, 32}) {
      if (micro >= minibatch) break;
      step(micro);
      const double t = BestOf(reps, [&] { step(micro); });
      const std::string name = micro ? "ppo: minibatch, micro-batches of " + std::to_string(micro)
                                     : std::string("ppo: minibatch fwd+bwd+adam");
      report(name.c_str(), (3 * fwd - first_layer) * minibatch, t, "sample", minibatch);
    }
  }
  // --- PPO update: one whole PpoUpdate at the config's settings (every
  // sample lagged, as in the overlapped schedule), with its micro-batches on
  // 1 thread and on 2 (a replica of the policy per extra thread) ---
  {
    const int64_t M = static_cast<int64_t>(cfg.ppo.num_envs) * cfg.ppo.horizon;
    RolloutBatch rb;
    rb.cloud = torch::randn({M, P, 6});
    rb.state = torch::randn({M, S});
    rb.actions = torch::randn({M, cfg.actor_critic.action_dim});
    rb.old_logp = torch::randn({M}) - 10;
    rb.old_mean = torch::zeros({M, cfg.actor_critic.action_dim});
    rb.old_log_std = torch::full({cfg.actor_critic.action_dim}, cfg.actor_critic.init_log_std);
    rb.returns = torch::randn({M});
    rb.advantages = torch::randn({M});
    rb.policy_lag = torch::ones({M});
    ActorCritic replica(cfg.actor_critic, P, S);
    torch::optim::Adam opt(ac->parameters(), torch::optim::AdamOptions(3e-4));
    std::mt19937_64 rng(1);
    double lr = 3e-4;
    const double flops = static_cast<double>(M) * (cfg.ppo.epochs * (3 * fwd - first_layer) + fwd);  // + the proximal forward
    // Alternating micro-batch sizes and thread counts, the first round a warm-up.
    if (profile_ppo_s > 0) {
      const double t0 = Now();
      int64_t n = 0;
      for (; Now() - t0 < profile_ppo_s; ++n) PpoUpdate(cfg.ppo, *ac, opt, rb, &lr, rng, torch::kCPU, 1.f, 0, 0.f, {});
      std::printf("whole PpoUpdate, 1 thread: %lld updates, %.4f s each\n", static_cast<long long>(n), (Now() - t0) / n);
      return 0;
    }
    const std::vector<int> micros = {cfg.ppo.micro_batch, 8, 16, 32, 64, 128};
    std::vector<std::array<double, 2>> best(micros.size(), {1e30, 1e30});
    for (int r = 0; r <= reps; ++r) {
      for (size_t m = 0; m < micros.size(); ++m) {
        if (m > 0 && micros[m] == micros[0]) continue;
        PpoConfig pc = cfg.ppo;
        pc.micro_batch = micros[m];
        for (int threads : {1, 2}) {
          std::vector<PolicyNet*> replicas;
          if (threads == 2) replicas.push_back(replica.get());
          const double t0 = Now();
          PpoUpdate(pc, *ac, opt, rb, &lr, rng, torch::kCPU, 1.f, 0, 0.f, replicas);
          if (r > 0) best[m][threads - 1] = std::min(best[m][threads - 1], Now() - t0);
        }
      }
    }
    for (size_t m = 0; m < micros.size(); ++m) {
      if (m > 0 && micros[m] == micros[0]) continue;
      std::printf("ppo: whole update, %lld samples x %d epochs, micro-batches of %d: 1 thread %.4f s, 2 threads %.4f s (%.2fx)%s\n",
                  static_cast<long long>(M), cfg.ppo.epochs, micros[m], best[m][0], best[m][1],
                  best[m][0] / best[m][1], m == 0 ? " (the config's)" : "");
    }
    report("ppo: whole update, config's, 1 thread", flops, best[0][0], "sample", M);
    report("ppo: whole update, config's, 2 threads", flops, best[0][1], "sample", M);
  }
  // --- CP forward over `objects` clouds (maps refresh) and CP update ---
  ContactPredictor cp(cfg.contact_predictor);
  const double cpf = cp->ForwardFlops(N);
  if (!ppo_update_only) {
    torch::NoGradGuard ng;
    cp->eval();
    torch::Tensor pts = torch::cat({torch::rand({objects, N, 3}), (torch::rand({objects, N, 1}) > 0.5).to(torch::kFloat)}, -1);
    const double t = BestOf(std::min(reps, 2), [&] {
      for (int b = 0; b < objects; b += cp_batch) cp->forward(pts.narrow(0, b, std::min(cp_batch, objects - b)));
    });
    report("cp: forward (maps)", cpf * objects, t, "cloud", objects);
  }
  if (!ppo_update_only) {
    // Where the CP time goes: index computations (FPS, ball query, 3-NN) of
    // one forward over cp_batch clouds, which carry no FLOPs in the count.
    torch::Tensor xyz = torch::rand({cp_batch, N, 3});
    const double ti = BestOf(1, [&] {
      torch::Tensor px = xyz;
      std::vector<torch::Tensor> levels = {px};
      for (const auto& sa : cfg.contact_predictor.sa) {
        torch::Tensor c = Gather(px, FarthestPointSample(px, sa.npoint));
        BallQuery(px, c, sa.radius, sa.k);
        px = c.contiguous();
        levels.push_back(px);
      }
      for (size_t l = levels.size() - 1; l >= 1; --l) ThreeNN(levels[l - 1], levels[l]);
    });
    std::printf("  cp breakdown: FPS + ball query + 3-NN index work for %d clouds: %.4f s\n", cp_batch, ti);
  }
  if (!ppo_update_only) {
    torch::optim::Adam opt(cp->parameters(), torch::optim::AdamOptions(5e-5).weight_decay(1e-5));
    cp->train();
    torch::Tensor pts = torch::cat({torch::rand({cp_batch, N, 3}), (torch::rand({cp_batch, N, 1}) > 0.5).to(torch::kFloat)}, -1);
    torch::Tensor gt = torch::rand({cp_batch, N});
    auto step = [&] {
      torch::Tensor loss = (cp->forward(pts) - gt).pow(2).mean(1).sum();
      opt.zero_grad();
      loss.backward();
      opt.step();
    };
    step();
    const double t = BestOf(std::min(reps, 2), step);
    // First SA layer input (grouped xyz + features) needs no grad.
    const auto& sa0 = cfg.contact_predictor.sa[0];
    const double first = 2.0 * sa0.npoint * sa0.k * 7 * sa0.mlp[0];
    report("cp: update (22-object minibatch)", (3 * cpf - first) * cp_batch, t, "cloud", cp_batch);
  }
  // --- Trainer::Act end to end (assembly + forward + recording) ---
  if (!ppo_update_only) {
    LearnerConfig tc = cfg;
    tc.ppo.horizon = 1000000;  // never wait
    const int nobj = std::max(1, envs / 8);
    auto tr = Trainer::Create(tc, e2eaff::learner::testing::ToyObjects(nobj, std::max(N, 3000)),
                              e2eaff::learner::testing::ToyFingers(tc.observation.finger_points), {});
    if (!tr.ok()) { std::fprintf(stderr, "%s\n", std::string(tr.status().message()).c_str()); return 1; }
    std::vector<e2eaff::learner::testing::ToyEnv> toy(envs);
    StepBatch b;
    for (int e = 0; e < envs; ++e) {
      toy[e].object = e % nobj;
      EnvStep s;
      s.slot = e;
      s.object = e % nobj;
      s.now = toy[e].State();
      b.envs.push_back(s);
    }
    (*tr)->Act(b).IgnoreError();
    const double t = BestOf(reps, [&] {
      auto r = (*tr)->Act(b);
      for (int e = 0; e < envs; ++e) toy[e].Step(r->actions[e], &b.envs[e]);
    });
    report("act: Trainer::Act end to end", fwd * envs, t, "env", envs);
  }
  return 0;
}
