// The update: snapshot of the rollout, PPO, the CP update and maps, commit;
// and the background thread that runs it for the overlapped schedule.
#include <pthread.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "learner/ppo.h"
#include "learner/trainer_impl.h"

namespace e2eaff::learner {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

}  // namespace

Trainer::Impl::~Impl() {
  if (!update_thread.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(thread_mu);
    thread_exit = true;
  }
  thread_cv.notify_all();
  update_thread.join();
}

absl::Status Trainer::Impl::Snapshot(bool release_at_start) {
  if (pending) return absl::FailedPreconditionError("an update is already in flight");
  if (!Ready()) return absl::FailedPreconditionError("Update: not every recording slot has a full horizon");
  auto u = std::make_unique<PendingUpdate>();
  u->rollout = GatherRollout(slots, cfg.ppo.horizon, cloud_row, S, A);
  u->stage = stage;
  u->iteration = iteration;
  u->mean_success = MeanSuccess();
  u->task_reward_sum = task_reward_sum;
  u->task_reward_rows = task_reward_rows;
  task_reward_sum = 0;
  task_reward_rows = 0;
  u->two_stage_switch = stage == Stage::kTwoStageRl && iteration + 1 >= cfg.variant.two_stage_rl_iterations;
  u->train_cp = u->two_stage_switch || (stage == Stage::kEndToEnd && u->mean_success > cfg.cp_training.success_gate &&
                                        cfg.cp_training.epochs > 0);
  if (u->train_cp) {
    u->success = SuccessRates();
    u->buffers = buffers;  // acting keeps adding contacts while the CP trains on this copy
  }
  double fill = 0;
  for (const auto& b : buffers) fill += static_cast<double>(b.size()) / b.capacity();
  u->stats.buffer_fill = buffers.empty() ? 0 : fill / buffers.size();
  u->release_at_start = release_at_start;
  // Next segments: waiting slots keep s_H as row 0; joiners start recording;
  // dormant slots wait until they report again.
  for (auto& [id, s] : slots) {
    if (s.recording) {
      s.KeepLastObservation(cloud_row, S);
    } else if (!s.dormant) {
      s.recording = true;
      s.ClearSegment();
    }
  }
  pending = std::move(u);
  committed = false;
  return absl::OkStatus();
}

// Touches only the learning side and `u`: runs on the update thread in the
// overlapped schedule while the caller acts with the acting side.
void Trainer::Impl::Run(PendingUpdate& u) {
  const auto t_start = Clock::now();
  try {
    const GatheredRollout& g = u.rollout;
    UpdateStats& us = u.stats;
    const int64_t E = g.envs, H = g.horizon, M = E * H;
    // Not the rollout's rewards: PPO's hold gamma V(s_T) at every timeout.
    us.mean_reward = u.task_reward_rows ? u.task_reward_sum / u.task_reward_rows : 0;
    us.mean_success = u.mean_success;
    auto t0 = Clock::now();
    const double cpu0 = ThreadCpuSeconds();
    // V(s_H) from the learning side's critic: it holds the acting side's
    // values at the snapshot (nothing has trained since the last commit).
    PolicyOut last = Forward(ac, FromVec(g.next_cloud, {E, P, 6}), FromVec(g.next_state, {E, S}));
    torch::Tensor returns, adv;
    ComputeGae(FromVec(g.reward, {E, H}).t(), FromVec(g.value, {E, H}).t(), FromVec(g.done, {E, H}).t(), last.value,
               cfg.ppo.gamma, cfg.ppo.lambda, &returns, &adv);
    RolloutBatch rb;
    rb.cloud = torch::from_blob(const_cast<float*>(g.cloud.data()), {M, P, 6}, torch::kFloat);
    rb.state = FromVec(g.state, {M, S});
    rb.actions = FromVec(g.action, {M, A});
    rb.old_logp = FromVec(g.logp, {M});
    rb.old_mean = FromVec(g.mean, {M, A});
    rb.old_log_std = FromVec(g.log_std, {M, A});
    rb.returns = returns.t().contiguous().view({M});
    if (cfg.actor_critic.value_norm) {  // the critic learns (return - mu) / sigma; see ActorCriticConfig
      ac->UpdateValueNorm(rb.returns);
      const auto [mu, sigma] = ac->ValueNormMeanStd();
      rb.returns = (rb.returns - mu) / sigma;
      us.value_norm_mean = mu;
      us.value_norm_std = sigma;
    }
    rb.advantages = adv.t().contiguous().view({M});
    std::vector<float> lag(M);
    int64_t lag_max = 0;
    double lag_sum = 0;
    for (int64_t i = 0; i < M; ++i) {
      const int64_t l = u.iteration - g.version[i];
      lag[i] = static_cast<float>(l);
      lag_max = std::max(lag_max, l);
      lag_sum += static_cast<double>(l);
    }
    rb.policy_lag = FromVec(lag, {M});
    bool any_scripted = false;
    for (float v : g.scripted) any_scripted |= v > 0.5f;
    if (any_scripted) rb.scripted = FromVec(g.scripted, {M});
    const VariantConfig& var = cfg.variant;
    // variant.handoff_critic_iterations: the critic alone learns right after the warm start.
    const int64_t ppo_start = var.warm_start_iterations > 0
                                  ? int64_t{var.warm_start_iterations} + var.handoff_critic_iterations : 0;
    rb.critic_only = var.warm_start_iterations > 0 && u.iteration >= var.warm_start_iterations &&
                     u.iteration < ppo_start;
    // PPO's split of the batch after the warm start (variant.handoff_minibatches / _epochs).
    PpoConfig ppo_cfg = cfg.ppo;
    if (var.warm_start_iterations > 0 && u.iteration >= var.warm_start_iterations) {
      if (var.handoff_minibatches > 0) ppo_cfg.minibatches = var.handoff_minibatches;
      if (var.handoff_epochs > 0) ppo_cfg.epochs = var.handoff_epochs;
    }
    if (var.bc_aux_coef > 0 && !rb.critic_only) {
      rb.labelled = FromVec(g.labelled, {M});
      rb.labels = FromVec(g.label, {M, A});
    }
    if (var.warm_start_final_lr > 0 && u.iteration < var.warm_start_iterations) {
      const double f = var.warm_start_iterations > 1
                           ? static_cast<double>(u.iteration) / (var.warm_start_iterations - 1) : 1.0;
      ppo_lr = cfg.ppo.lr * std::pow(var.warm_start_final_lr / cfg.ppo.lr, f);
      for (auto& group : ac_opt->param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(ppo_lr);
    }
    if (rb.critic_only && u.iteration == var.warm_start_iterations) {
      ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
      ppo_lr = cfg.ppo.lr;
    }
    if (cfg.variant.handoff_lr > 0 && cfg.variant.warm_start_iterations > 0 && u.iteration == ppo_start) {
      // PPO's first update: a fresh optimiser (see VariantConfig::handoff_lr).
      ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(),
                                                    torch::optim::AdamOptions(cfg.variant.handoff_lr));
      ppo_lr = cfg.variant.handoff_lr;
    }
    if (demo_replay) {
      if (any_scripted) demo_replay->Add(rb.cloud, rb.state, rb.actions, rb.scripted, learn_rng);
      // Replayed rows: in PPO's steps after the handoff, and in the warm
      // start's cloning steps with warm_start_replay_batch.
      const bool cloning = any_scripted && var.warm_start_replay_batch > 0;
      if ((cloning || (!any_scripted && u.iteration >= ppo_start)) && demo_replay->size() > 0) {
        const int epochs = cloning && var.warm_start_epochs > 0 ? var.warm_start_epochs : ppo_cfg.epochs;
        const int64_t per_step = cloning ? var.warm_start_replay_batch : var.demo_replay_batch;
        const int64_t rows = per_step * epochs * ppo_cfg.minibatches;
        demo_replay->Sample(rows, learn_rng, &rb.demo_cloud, &rb.demo_state, &rb.demo_label);
        rb.demo_coef = var.demo_replay_coef;
      }
      us.demo_replay_size = demo_replay->size();
    }
    std::vector<PolicyNet*> replicas;
    for (ActorCritic& r : ac_replicas) replicas.push_back(r.get());
    PpoStats ps = PpoUpdate(ppo_cfg, *ac, *ac_opt, rb, &ppo_lr, learn_rng, device, cfg.variant.bc_coef,
                            any_scripted ? cfg.variant.warm_start_epochs : 0, cfg.variant.bc_aux_coef, replicas);
    if (var.warm_start_weight_ema > 0 && u.iteration < var.warm_start_iterations) {
      AverageWarmStartWeights(u.iteration == var.warm_start_iterations - 1);
    }
    if (cfg.ppo.eval_weight_ema > 0) UpdateEvalAverage();
    us.ppo_seconds = Seconds(t0);
    us.ppo_cpu_seconds = ThreadCpuSeconds() - cpu0 + ps.helper_cpu_seconds;
    us.samples = M;
    us.policy_loss = ps.policy_loss; us.value_loss = ps.value_loss; us.entropy = ps.entropy; us.kl = ps.kl;
    us.lr = ps.lr; us.clip_fraction = ps.clip_fraction;
    us.policy_lag_mean = M ? lag_sum / M : 0;
    us.policy_lag_max = lag_max;
    us.first_ratio_dev_current = ps.first_ratio_dev_current;
    us.first_ratio_dev_lagged = ps.first_ratio_dev_lagged;
    us.behaviour_weight_min = ps.behaviour_weight_min;
    us.behaviour_weight_max = ps.behaviour_weight_max;
    us.scripted_samples = ps.scripted_samples;
    us.bc_loss = ps.bc_loss;
    us.labelled_samples = ps.labelled_samples;
    us.bc_aux_loss = ps.bc_aux_loss;
    us.demo_samples = ps.demo_samples;
    us.demo_loss = ps.demo_loss;
    us.nonfinite_steps = ps.nonfinite_steps;
    if (u.train_cp) {
      auto t1 = Clock::now();
      const double cpu1 = ThreadCpuSeconds();
      const int rounds = u.two_stage_switch ? cfg.variant.two_stage_cp_rounds : 1;
      double l = 0;
      int steps = 0;
      for (int r = 0; r < rounds; ++r) {
        auto [lr_, st_] = TrainCpOnce(u.buffers, u.success);
        l += lr_ * st_;
        steps += st_;
      }
      us.cp_trained = u.two_stage_switch ? steps > 0 : true;
      us.cp_steps = steps;
      us.cp_loss = steps ? l / steps : 0;
      us.cp_seconds = Seconds(t1);
      auto t2 = Clock::now();
      u.maps = ComputeMaps(cp_learn);
      us.map_seconds = Seconds(t2);
      us.cp_cpu_seconds = ThreadCpuSeconds() - cpu1;
    }
    us.cp_lr = cfg.cp_training.lr;
    us.iteration = u.iteration + 1;
    us.stage = StageName(u.two_stage_switch ? Stage::kTwoStageFinetune : u.stage);
  } catch (const std::exception& ex) {
    u.status = absl::InternalError(absl::StrCat("Trainer update: ", ex.what()));
  }
  u.stats.update_seconds = Seconds(t_start);
}

absl::StatusOr<UpdateStats> Trainer::Impl::Commit() {
  PendingUpdate& u = *pending;
  committed = true;
  if (!u.status.ok()) return u.status;
  CopyValuesOf(*ac, *actor);
  if (u.train_cp) {
    CopyValuesOf(*cp_learn, *cp);
    maps = std::move(u.maps);
    model_version++;
  }
  if (u.two_stage_switch) stage = Stage::kTwoStageFinetune;
  iteration++;
  u.stats.act_seconds = act_seconds;
  u.stats.assemble_seconds = assemble_seconds;
  u.stats.act_cpu_seconds = act_cpu_seconds;
  act_seconds = assemble_seconds = act_cpu_seconds = 0;
  return u.stats;
}

absl::StatusOr<UpdateResult> Trainer::Impl::UpdateNow() {
  if (pending) return absl::FailedPreconditionError("Update: an overlapped update is in flight; call FinishUpdate");
  absl::Status st = Snapshot(false);
  if (!st.ok()) return st;
  Run(*pending);
  auto stats = Commit();
  if (!stats.ok()) {
    pending.reset();
    committed = false;
    return stats.status();
  }
  UpdateResult res;
  res.stats = *stats;
  res.released = Release(*pending, actor);  // the new policy acts next
  pending.reset();
  committed = false;
  return res;
}

absl::StatusOr<ActResult> Trainer::Impl::StartOverlapped() {
  absl::Status st = Snapshot(true);
  if (!st.ok()) return st;
  // The policy that collected this rollout acts on while it trains.
  ActResult released = Release(*pending, actor);
  if (!update_thread.joinable()) update_thread = std::thread([this] { UpdateThreadMain(); });
  {
    std::lock_guard<std::mutex> lock(thread_mu);
    thread_has_job = true;
  }
  thread_cv.notify_all();
  return released;
}

namespace {

// avg <- tau * avg + (1 - tau) * cur for parameters; buffers (batch-norm
// statistics, counters) copied from `cur`. A null `avg` starts as a copy.
void BlendWeights(const ActorCriticConfig& c, int points, int state_dim, const torch::Device& device, float tau,
                  ActorCritic& cur, ActorCritic* avg) {
  torch::NoGradGuard no_grad;
  if (!*avg) {
    *avg = ActorCritic(c, points, state_dim);
    (*avg)->to(device);
    CopyValuesOf(*cur, **avg);
    return;
  }
  auto a = (*avg)->parameters();
  auto p = cur->parameters();
  for (size_t i = 0; i < a.size(); ++i) a[i].mul_(tau).add_(p[i], 1.f - tau);
  auto ab = (*avg)->buffers();
  auto pb = cur->buffers();
  for (size_t i = 0; i < ab.size(); ++i) ab[i].copy_(pb[i]);
}

}  // namespace

void Trainer::Impl::AverageWarmStartWeights(bool last) {
  BlendWeights(cfg.actor_critic, P, S, device, static_cast<float>(cfg.variant.warm_start_weight_ema), ac,
               &ac_weight_ema);
  if (last) {
    // Adam's moments stay those of the last update's parameters: they are
    // running gradient statistics, not tied to one point.
    CopyValuesOf(*ac_weight_ema, *ac);
    ac_weight_ema = nullptr;
  }
}

void Trainer::Impl::UpdateEvalAverage() {
  BlendWeights(cfg.actor_critic, P, S, device, static_cast<float>(cfg.ppo.eval_weight_ema), ac, &ac_eval_ema);
}

void Trainer::Impl::UpdateThreadMain() {
  pthread_setname_np(pthread_self(), "e2eaff-update");  // for top -H and perf --comm
  // A new thread starts with OpenMP's default team size (all cores), not the
  // trainer's: set it, so acting and updating together use cfg.threads each.
  torch::set_num_threads(cfg.update_threads > 0 ? cfg.update_threads : cfg.threads);
  while (true) {
    PendingUpdate* job = nullptr;
    {
      std::unique_lock<std::mutex> lock(thread_mu);
      thread_cv.wait(lock, [&] { return thread_has_job || thread_exit; });
      if (thread_exit) return;
      thread_has_job = false;
      job = pending.get();
    }
    Run(*job);
    {
      std::lock_guard<std::mutex> lock(thread_mu);
      job->finished = true;
    }
    thread_cv.notify_all();
    // Under callback_mu, so that SetUpdateDoneCallback returns only once no
    // call of the previous callback is running (its owner may then go away).
    std::lock_guard<std::mutex> lock(callback_mu);
    if (on_update_done) on_update_done();
  }
}

bool Trainer::Impl::UpdateFinished() const { return pending != nullptr && (committed || pending->finished.load()); }

void Trainer::Impl::Quiesce() {
  if (!pending || committed) return;
  if (pending->release_at_start) {
    std::unique_lock<std::mutex> lock(thread_mu);
    thread_cv.wait(lock, [&] { return pending->finished.load(); });
  }
  (void)Commit();  // an error stays in pending->status for Finish
}

absl::StatusOr<UpdateResult> Trainer::Impl::Finish() {
  if (!pending) return absl::FailedPreconditionError("FinishUpdate: no update in flight");
  Quiesce();
  absl::Status st = pending->status;
  UpdateResult res;
  res.stats = pending->stats;
  pending.reset();
  committed = false;
  if (!st.ok()) return st;
  return res;
}

torch::Tensor Trainer::Impl::CpInput(const std::vector<int>& objs, bool augment, std::mt19937_64* augment_rng) const {
  const int N = cfg.observation.object_points;
  std::vector<float> buf(objs.size() * N * 4);
  std::uniform_real_distribution<float> u(cfg.cp_training.scale_min, cfg.cp_training.scale_max);
  for (size_t b = 0; b < objs.size(); ++b) {
    const PreparedObject& po = prepared[objs[b]];
    Eigen::Vector3f sc = Eigen::Vector3f::Ones();
    if (augment) sc = Eigen::Vector3f(u(*augment_rng), u(*augment_rng), u(*augment_rng));
    for (int i = 0; i < N; ++i) {
      float* o = &buf[(b * N + i) * 4];
      const Eigen::Vector3f p = po.closed_in_object[i].cwiseProduct(sc);
      o[0] = p.x(); o[1] = p.y(); o[2] = p.z(); o[3] = po.mask_f[i];
    }
  }
  return FromVec(buf, {static_cast<int64_t>(objs.size()), N, 4}).to(device);
}

std::vector<std::vector<float>> Trainer::Impl::ComputeMaps(ContactPredictor& net) const {
  torch::NoGradGuard ng;
  net->eval();
  const int n = static_cast<int>(objects.size());
  const int mb = cfg.cp_training.minibatch_objects;
  std::vector<std::vector<float>> out_maps(n);
  for (int b = 0; b < n; b += mb) {
    std::vector<int> objs;
    for (int o = b; o < std::min(n, b + mb); ++o) objs.push_back(o);
    torch::Tensor out = net->forward(CpInput(objs, false, nullptr)).to(torch::kCPU).contiguous();
    for (size_t k = 0; k < objs.size(); ++k) {
      const float* p = out[k].data_ptr<float>();
      auto& m = out_maps[objs[k]];
      m.assign(p, p + out.size(1));
      for (size_t i = 0; i < m.size(); ++i) m[i] *= prepared[objs[k]].mask_f[i];
    }
  }
  return out_maps;
}

void Trainer::Impl::RefreshMaps() {
  maps = ComputeMaps(cp);
  model_version++;
}

// One CP update (cp_training.epochs epochs over all objects) of the learning
// side's CP. Returns the mean loss and the number of optimiser steps.
std::pair<double, int> Trainer::Impl::TrainCpOnce(const std::vector<ContactBuffer>& bufs,
                                                  const std::vector<float>& s) {
  const auto gt = DynamicGroundTruth(cfg.contact_buffer, prepared, bufs);
  const int n = static_cast<int>(objects.size());
  const int N = cfg.observation.object_points;
  double loss_sum = 0;
  int steps = 0;
  cp_learn->train();
  for (int ep = 0; ep < cfg.cp_training.epochs; ++ep) {
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), learn_rng);
    for (int b = 0; b < n; b += cfg.cp_training.minibatch_objects) {
      std::vector<int> objs(order.begin() + b, order.begin() + std::min(n, b + cfg.cp_training.minibatch_objects));
      torch::Tensor in = CpInput(objs, true, &learn_rng);
      std::vector<float> target(objs.size() * N), w(objs.size());
      for (size_t k = 0; k < objs.size(); ++k) {
        std::copy(gt[objs[k]].begin(), gt[objs[k]].end(), target.begin() + k * N);
        w[k] = s[objs[k]];
      }
      torch::Tensor t = FromVec(target, {static_cast<int64_t>(objs.size()), N}).to(device);
      torch::Tensor wt = FromVec(w, {static_cast<int64_t>(objs.size())}).to(device);
      torch::Tensor pred = cp_learn->forward(in);
      torch::Tensor loss = cfg.cp_training.loss_weight * (wt * (pred - t).pow(2).mean(1)).sum();
      cp_opt->zero_grad();
      loss.backward();
      cp_opt->step();
      loss_sum += loss.item<double>();
      steps++;
    }
  }
  return {steps ? loss_sum / steps : 0.0, steps};
}

}  // namespace e2eaff::learner
