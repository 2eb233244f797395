#include "learner/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <set>
#include <sstream>

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "learner/checkpoint_file.h"
#include "learner/contact_buffer.h"
#include "learner/networks.h"
#include "learner/point_ops.h"
#include "learner/ppo.h"

namespace e2eaff::learner {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

const char* StageName(Stage s) {
  switch (s) {
    case Stage::kEndToEnd: return "end_to_end";
    case Stage::kNoCp: return "no_cp";
    case Stage::kTwoStageRl: return "two_stage_rl";
    case Stage::kTwoStageFinetune: return "two_stage_finetune";
  }
  return "?";
}

// One environment slot's rollout record for the current iteration.
struct Slot {
  int32_t object = -1;
  bool recording = false;  // contributes to the current iteration
  bool waiting = false;    // holds `horizon` transitions + s_H
  float success_ema = 0.f;
  int count = 0;           // closed transitions
  // Observation rows (count [+1 pending or s_H]).
  std::vector<float> cloud, state;
  // Opened transitions (count [+1 pending]).
  std::vector<float> action, mean, logp, value;
  // Closed transitions.
  std::vector<float> reward, done;
  int ObsRows(int64_t cloud_row) const { return static_cast<int>(cloud.size() / cloud_row); }
  int OpenRows(int a) const { return static_cast<int>(action.size() / a); }
  bool PendingOpen(int a) const { return OpenRows(a) > count; }
  void ClearSegment() {
    count = 0;
    waiting = false;
    cloud.clear(); state.clear(); action.clear(); mean.clear(); logp.clear(); value.clear();
    reward.clear(); done.clear();
  }
};

template <typename T>
void Append(std::vector<T>* v, const T* p, size_t n) { v->insert(v->end(), p, p + n); }

torch::Tensor FromVec(const std::vector<float>& v, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat).clone();
}

}  // namespace

struct Trainer::Impl {
  LearnerConfig cfg;
  std::vector<ObjectInfo> objects;
  std::vector<PreparedObject> prepared;
  FingerClouds fingers;
  std::vector<std::string> hashes;
  torch::Device device{torch::kCPU};
  int P = 0, S = 0, A = 11;
  int64_t cloud_row = 0;

  ContactPredictor cp{nullptr};
  std::unique_ptr<torch::optim::Adam> cp_opt;
  ActorCritic ac{nullptr};
  std::unique_ptr<torch::optim::Adam> ac_opt;
  double ppo_lr = 3e-4;

  std::vector<ContactBuffer> buffers;
  std::vector<std::vector<float>> maps;
  std::map<int32_t, Slot> slots;
  std::mt19937_64 rng;
  int64_t iteration = 0, env_steps = 0, model_version = 0;
  Stage stage = Stage::kEndToEnd;

  bool AffOn() const {
    return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.affordance_channel;
  }
  bool MpoOn() const { return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.use_mpo; }
  bool MprOn() const { return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.use_mpr; }

  void BuildNetworks() {
    cp = ContactPredictor(cfg.contact_predictor);
    cp->to(device);
    cp_opt = std::make_unique<torch::optim::Adam>(
        cp->parameters(), torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
    ac = ActorCritic(cfg.actor_critic, P, S);
    ac->to(device);
    ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
    ppo_lr = cfg.ppo.lr;
  }

  ObservationSwitches Switches(int object) const {
    ObservationSwitches sw;
    sw.affordance_channel = AffOn();
    sw.mpo = MpoOn();
    if (cfg.variant.multi_task) {
      sw.num_tasks = cfg.variant.num_tasks;
      sw.task_index = objects[object].task_index;
    }
    return sw;
  }

  Eigen::Vector3f Assemble(int object, const EnvState& st, float* cloud, float* state) const {
    return AssembleObservation(cfg.observation, prepared[object], maps[object], fingers.finger1, fingers.finger2, st,
                               Switches(object), cloud, state);
  }

  // Policy forward (no grad) over rows; results on CPU.
  PolicyOut Forward(const torch::Tensor& cloud, const torch::Tensor& state) {
    torch::NoGradGuard ng;
    ac->eval();
    const int64_t R = cloud.size(0);
    const int64_t chunk = cfg.ppo.act_chunk > 0 ? cfg.ppo.act_chunk : std::max<int64_t>(R, 1);
    std::vector<torch::Tensor> means, values;
    torch::Tensor log_std;
    for (int64_t b = 0; b < R; b += chunk) {
      const int64_t n = std::min(chunk, R - b);
      PolicyOut o = ac->Evaluate(cloud.narrow(0, b, n).to(device), state.narrow(0, b, n).to(device));
      means.push_back(o.mean.to(torch::kCPU));
      values.push_back(o.value.to(torch::kCPU));
      log_std = o.log_std.detach().to(torch::kCPU).clone();
    }
    if (R == 0) return {torch::zeros({0, A}), ac->named_parameters()["log_std"].detach().to(torch::kCPU), torch::zeros({0})};
    return {torch::cat(means).contiguous(), log_std.contiguous(), torch::cat(values).contiguous()};
  }

  std::vector<float> SuccessRates() const {
    std::vector<double> sum(objects.size(), 0.0);
    std::vector<int> n(objects.size(), 0);
    for (const auto& [id, s] : slots) {
      sum[s.object] += s.success_ema;
      n[s.object]++;
    }
    std::vector<float> r(objects.size(), 0.f);
    for (size_t o = 0; o < objects.size(); ++o) r[o] = n[o] ? static_cast<float>(sum[o] / n[o]) : 0.f;
    return r;
  }
  double MeanSuccess() const {
    std::vector<float> r = SuccessRates();
    std::set<int> with;
    for (const auto& [id, s] : slots) with.insert(s.object);
    if (with.empty()) return 0.0;
    double m = 0;
    for (int o : with) m += r[o];
    return m / with.size();
  }

  torch::Tensor CpInput(const std::vector<int>& objs, bool augment) {
    const int N = cfg.observation.object_points;
    std::vector<float> buf(objs.size() * N * 4);
    std::uniform_real_distribution<float> u(cfg.cp_training.scale_min, cfg.cp_training.scale_max);
    for (size_t b = 0; b < objs.size(); ++b) {
      const PreparedObject& po = prepared[objs[b]];
      Eigen::Vector3f sc = Eigen::Vector3f::Ones();
      if (augment) sc = Eigen::Vector3f(u(rng), u(rng), u(rng));
      for (int i = 0; i < N; ++i) {
        float* o = &buf[(b * N + i) * 4];
        const Eigen::Vector3f p = po.closed_in_object[i].cwiseProduct(sc);
        o[0] = p.x(); o[1] = p.y(); o[2] = p.z(); o[3] = po.mask_f[i];
      }
    }
    return FromVec(buf, {static_cast<int64_t>(objs.size()), N, 4}).to(device);
  }

  void RefreshMaps() {
    torch::NoGradGuard ng;
    cp->eval();
    const int n = static_cast<int>(objects.size());
    const int mb = cfg.cp_training.minibatch_objects;
    for (int b = 0; b < n; b += mb) {
      std::vector<int> objs;
      for (int o = b; o < std::min(n, b + mb); ++o) objs.push_back(o);
      torch::Tensor out = cp->forward(CpInput(objs, false)).to(torch::kCPU).contiguous();
      for (size_t k = 0; k < objs.size(); ++k) {
        const float* p = out[k].data_ptr<float>();
        auto& m = maps[objs[k]];
        m.assign(p, p + out.size(1));
        for (size_t i = 0; i < m.size(); ++i) m[i] *= prepared[objs[k]].mask_f[i];
      }
    }
    model_version++;
  }

  // One CP update (cp_training.epochs epochs over all objects). Returns the
  // mean loss and the number of optimiser steps.
  std::pair<double, int> TrainCpOnce() {
    const auto gt = DynamicGroundTruth(cfg.contact_buffer, prepared, buffers);
    const std::vector<float> s = SuccessRates();
    const int n = static_cast<int>(objects.size());
    const int N = cfg.observation.object_points;
    double loss_sum = 0;
    int steps = 0;
    cp->train();
    for (int ep = 0; ep < cfg.cp_training.epochs; ++ep) {
      std::vector<int> order(n);
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
      for (int b = 0; b < n; b += cfg.cp_training.minibatch_objects) {
        std::vector<int> objs(order.begin() + b, order.begin() + std::min(n, b + cfg.cp_training.minibatch_objects));
        torch::Tensor in = CpInput(objs, true);
        std::vector<float> target(objs.size() * N), w(objs.size());
        for (size_t k = 0; k < objs.size(); ++k) {
          std::copy(gt[objs[k]].begin(), gt[objs[k]].end(), target.begin() + k * N);
          w[k] = s[objs[k]];
        }
        torch::Tensor t = FromVec(target, {static_cast<int64_t>(objs.size()), N}).to(device);
        torch::Tensor wt = FromVec(w, {static_cast<int64_t>(objs.size())}).to(device);
        torch::Tensor pred = cp->forward(in);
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

  // Samples actions for rows (given in order) and fills out.
  void Sample(const PolicyOut& o, int64_t row, bool deterministic, float* raw) {
    const float* m = o.mean.data_ptr<float>() + row * A;
    const float* ls = o.log_std.data_ptr<float>();
    std::normal_distribution<float> nd(0.f, 1.f);
    for (int a = 0; a < A; ++a) raw[a] = deterministic ? m[a] : m[a] + std::exp(ls[a]) * nd(rng);
  }
  void Emit(const float* raw, std::array<float, 11>* out) const {
    for (int a = 0; a < A; ++a) (*out)[a] = cfg.ppo.clip_actions ? std::min(1.f, std::max(-1.f, raw[a])) : raw[a];
  }

  absl::Status Validate(const StepBatch& batch, bool train) const {
    std::set<int32_t> seen;
    for (size_t i = 0; i < batch.envs.size(); ++i) {
      const EnvStep& e = batch.envs[i];
      const std::string w = absl::StrCat("envs[", i, "]");
      if (e.slot < 0) return absl::InvalidArgumentError(absl::StrCat(w, ".slot: must be >= 0, got ", e.slot));
      if (!seen.insert(e.slot).second)
        return absl::InvalidArgumentError(absl::StrCat(w, ".slot: ", e.slot, " appears twice in the batch"));
      if (e.object < 0 || e.object >= static_cast<int>(objects.size()))
        return absl::InvalidArgumentError(
            absl::StrCat(w, ".object: must be in [0, ", objects.size(), "), got ", e.object));
      absl::Status st = ValidateEnvState(e.now, w + ".now");
      if (!st.ok()) return st;
      if (e.has_terminal && !(st = ValidateEnvState(e.terminal, w + ".terminal")).ok()) return st;
      if (!std::isfinite(e.task_reward)) return absl::InvalidArgumentError(absl::StrCat(w, ".task_reward: not finite"));
      for (size_t c = 0; c < e.contacts_in_part.size(); ++c)
        if (!e.contacts_in_part[c].allFinite())
          return absl::InvalidArgumentError(absl::StrCat(w, ".contacts_in_part[", c, "]: not finite"));
      if (train) {
        auto it = slots.find(e.slot);
        if (it != slots.end() && it->second.waiting && it->second.object == e.object)
          return absl::FailedPreconditionError(
              absl::StrCat(w, ".slot: ", e.slot, " is waiting for Update(); no step was expected"));
      }
    }
    return absl::OkStatus();
  }

  absl::StatusOr<ActResult> Act(const StepBatch& batch, ActMode mode) {
    const bool train = mode == ActMode::kTrain;
    absl::Status st = Validate(batch, train);
    if (!st.ok()) return st;
    const int64_t B = static_cast<int64_t>(batch.envs.size());
    const int H = cfg.ppo.horizon;
    // Is the iteration fresh (no recording slot has a closed transition)?
    bool fresh = true;
    for (const auto& [id, s] : slots)
      if (s.recording && (s.count > 0 || s.waiting)) fresh = false;
    // Rows: one per env, plus terminal rows for timeout bootstraps.
    std::vector<int64_t> term_row(B, -1);
    int64_t R = B;
    if (train && cfg.ppo.bootstrap_timeouts)
      for (int64_t i = 0; i < B; ++i) {
        const EnvStep& e = batch.envs[i];
        auto it = slots.find(e.slot);
        if (e.done && e.timeout && e.has_terminal && it != slots.end() && it->second.recording &&
            it->second.object == e.object && it->second.PendingOpen(A))
          term_row[i] = R++;
      }
    std::vector<float> cloud(R * cloud_row), state(R * S);
    std::vector<Eigen::Vector3f> mp(B);
    for (int64_t i = 0; i < B; ++i) {
      const EnvStep& e = batch.envs[i];
      mp[i] = Assemble(e.object, e.now, &cloud[i * cloud_row], &state[i * S]);
      if (term_row[i] >= 0) Assemble(e.object, e.terminal, &cloud[term_row[i] * cloud_row], &state[term_row[i] * S]);
    }
    PolicyOut out = Forward(FromVec(cloud, {R, P, 6}), FromVec(state, {R, S}));
    const float* val = out.value.data_ptr<float>();
    ActResult res;
    res.slot.resize(B); res.acted.assign(B, 0); res.actions.assign(B, {}); res.total_reward.assign(B, 0.f);
    res.mpr.assign(B, 0.f);
    std::vector<float> raw(A);
    for (int64_t i = 0; i < B; ++i) {
      const EnvStep& e = batch.envs[i];
      res.slot[i] = e.slot;
      auto it = slots.find(e.slot);
      const bool known = train ? (it != slots.end() && it->second.object == e.object) : true;
      float mpr = 0.f;
      if (MprOn()) {
        const bool use_term = e.done && e.has_terminal;
        const Eigen::Vector3f m =
            use_term ? MaxPoint(cfg.observation, prepared[e.object], maps[e.object], e.terminal) : mp[i];
        mpr = MaxPointReward(cfg.reward, use_term ? e.terminal.hand_tip : e.now.hand_tip, m);
      }
      const bool outcome = train ? (it != slots.end() && known) : true;
      if (outcome) {
        res.mpr[i] = mpr;
        res.total_reward[i] = e.task_reward + mpr;
      }
      if (!train) {
        Sample(out, i, true, raw.data());
        Emit(raw.data(), &res.actions[i]);
        res.acted[i] = 1;
        continue;
      }
      if (it != slots.end() && !known) {  // object changed: drop and rejoin
        slots.erase(it);
        it = slots.end();
      }
      if (it == slots.end()) {
        Slot s;
        s.object = e.object;
        s.recording = fresh;
        it = slots.emplace(e.slot, std::move(s)).first;
      } else if (!it->second.recording && fresh) {
        it->second.ClearSegment();  // a dropped (dormant) slot rejoins like a new one
        it->second.recording = true;
      }
      Slot& s = it->second;
      if (outcome) {
        for (const auto& c : e.contacts_in_part)
          buffers[e.object].Add({c, e.task_reward}, cfg.contact_buffer.eviction, rng);
        if (e.done) {
          const float k = cfg.cp_training.success_ema;
          s.success_ema = k * s.success_ema + (1.f - k) * (e.success ? 1.f : 0.f);
        }
        if (s.recording && s.PendingOpen(A)) {
          float r = res.total_reward[i];
          if (e.done && e.timeout && cfg.ppo.bootstrap_timeouts)
            r += cfg.ppo.gamma * (term_row[i] >= 0 ? val[term_row[i]] : s.value.back());
          s.reward.push_back(r);
          s.done.push_back(e.done ? 1.f : 0.f);
          s.count++;
          env_steps++;
        }
      }
      if (s.recording && s.count >= H) {
        Append(&s.cloud, &cloud[i * cloud_row], cloud_row);
        Append(&s.state, &state[i * S], S);
        s.waiting = true;
        continue;  // acted = 0
      }
      Sample(out, i, false, raw.data());
      Emit(raw.data(), &res.actions[i]);
      res.acted[i] = 1;
      if (s.recording) {
        Append(&s.cloud, &cloud[i * cloud_row], cloud_row);
        Append(&s.state, &state[i * S], S);
        Append(&s.action, raw.data(), A);
        Append(&s.mean, out.mean.data_ptr<float>() + i * A, A);
        const torch::Tensor lp = GaussianLogProb(torch::from_blob(raw.data(), {A}), out.mean[i], out.log_std);
        s.logp.push_back(lp.item<float>());
        s.value.push_back(val[i]);
      }
    }
    return res;
  }

  bool Ready() const {
    bool any = false;
    for (const auto& [id, s] : slots)
      if (s.recording) {
        if (!s.waiting) return false;
        any = true;
      }
    return any;
  }

  absl::StatusOr<UpdateResult> Update() {
    if (!Ready()) return absl::FailedPreconditionError("Update: not every recording slot has a full horizon");
    UpdateResult res;
    UpdateStats& us = res.stats;
    const int H = cfg.ppo.horizon;
    std::vector<int32_t> ids;
    for (const auto& [id, s] : slots)
      if (s.recording) ids.push_back(id);
    const int64_t E = static_cast<int64_t>(ids.size()), M = E * H;
    std::vector<float> cl(M * cloud_row), stt(M * S), act(M * A), mean(M * A), logp(M), value(M), rew(M), dn(M);
    std::vector<float> ncl(E * cloud_row), nst(E * S);
    double rsum = 0;
    for (int64_t e = 0; e < E; ++e) {
      const Slot& s = slots[ids[e]];
      std::copy(s.cloud.begin(), s.cloud.begin() + H * cloud_row, cl.begin() + e * H * cloud_row);
      std::copy(s.cloud.begin() + H * cloud_row, s.cloud.begin() + (H + 1) * cloud_row, ncl.begin() + e * cloud_row);
      std::copy(s.state.begin(), s.state.begin() + H * S, stt.begin() + e * H * S);
      std::copy(s.state.begin() + H * S, s.state.begin() + (H + 1) * S, nst.begin() + e * S);
      std::copy(s.action.begin(), s.action.begin() + H * A, act.begin() + e * H * A);
      std::copy(s.mean.begin(), s.mean.begin() + H * A, mean.begin() + e * H * A);
      std::copy(s.logp.begin(), s.logp.begin() + H, logp.begin() + e * H);
      std::copy(s.value.begin(), s.value.begin() + H, value.begin() + e * H);
      std::copy(s.reward.begin(), s.reward.begin() + H, rew.begin() + e * H);
      std::copy(s.done.begin(), s.done.begin() + H, dn.begin() + e * H);
      for (int t = 0; t < H; ++t) rsum += s.reward[t];
    }
    us.mean_reward = M ? rsum / M : 0;
    torch::Tensor next_cloud = FromVec(ncl, {E, P, 6}), next_state = FromVec(nst, {E, S});
    auto t0 = Clock::now();
    PolicyOut last = Forward(next_cloud, next_state);
    torch::Tensor returns, adv;
    ComputeGae(FromVec(rew, {E, H}).t(), FromVec(value, {E, H}).t(), FromVec(dn, {E, H}).t(), last.value,
               cfg.ppo.gamma, cfg.ppo.lambda, &returns, &adv);
    RolloutBatch rb;
    rb.cloud = FromVec(cl, {M, P, 6});
    rb.state = FromVec(stt, {M, S});
    rb.actions = FromVec(act, {M, A});
    rb.old_logp = FromVec(logp, {M});
    rb.old_mean = FromVec(mean, {M, A});
    rb.old_log_std = last.log_std.clone();
    rb.returns = returns.t().contiguous().view({M});
    rb.advantages = adv.t().contiguous().view({M});
    cl.clear(); cl.shrink_to_fit();
    PpoStats ps = PpoUpdate(cfg.ppo, *ac, *ac_opt, rb, &ppo_lr, rng, device);
    us.ppo_seconds = Seconds(t0);
    us.samples = M;
    us.policy_loss = ps.policy_loss; us.value_loss = ps.value_loss; us.entropy = ps.entropy; us.kl = ps.kl;
    us.lr = ps.lr; us.clip_fraction = ps.clip_fraction;
    us.mean_success = MeanSuccess();
    auto t1 = Clock::now();
    if (stage == Stage::kTwoStageRl && iteration + 1 >= cfg.variant.two_stage_rl_iterations) {
      double l = 0;
      int steps = 0;
      for (int r = 0; r < cfg.variant.two_stage_cp_rounds; ++r) {
        auto [lr_, st_] = TrainCpOnce();
        l += lr_ * st_;
        steps += st_;
      }
      us.cp_trained = steps > 0;
      us.cp_steps = steps;
      us.cp_loss = steps ? l / steps : 0;
      us.cp_seconds = Seconds(t1);
      auto t2 = Clock::now();
      RefreshMaps();
      us.map_seconds = Seconds(t2);
      stage = Stage::kTwoStageFinetune;
    } else if (stage == Stage::kEndToEnd && us.mean_success > cfg.cp_training.success_gate &&
               cfg.cp_training.epochs > 0) {
      auto [l, steps] = TrainCpOnce();
      us.cp_trained = true;
      us.cp_steps = steps;
      us.cp_loss = l;
      us.cp_seconds = Seconds(t1);
      auto t2 = Clock::now();
      RefreshMaps();
      us.map_seconds = Seconds(t2);
    }
    us.cp_lr = cfg.cp_training.lr;
    double fill = 0;
    for (const auto& b : buffers) fill += static_cast<double>(b.size()) / b.capacity();
    us.buffer_fill = buffers.empty() ? 0 : fill / buffers.size();
    iteration++;
    us.iteration = iteration;
    us.stage = StageName(stage);
    // Next iteration: waiting slots keep s_H as row 0; joiners start recording.
    for (auto& [id, s] : slots) {
      if (s.recording) {
        std::vector<float> c(s.cloud.end() - cloud_row, s.cloud.end()), st(s.state.end() - S, s.state.end());
        s.ClearSegment();
        s.cloud = std::move(c);
        s.state = std::move(st);
      } else {
        s.recording = true;
        s.ClearSegment();
      }
    }
    // Release the waiting slots' actions with the new policy.
    PolicyOut o = Forward(next_cloud, next_state);
    ActResult& ar = res.released;
    std::vector<float> raw(A);
    for (int64_t e = 0; e < E; ++e) {
      Slot& s = slots[ids[e]];
      Sample(o, e, false, raw.data());
      std::array<float, 11> a{};
      Emit(raw.data(), &a);
      ar.slot.push_back(ids[e]);
      ar.acted.push_back(1);
      ar.actions.push_back(a);
      ar.total_reward.push_back(0.f);
      ar.mpr.push_back(0.f);
      Append(&s.action, raw.data(), A);
      Append(&s.mean, o.mean.data_ptr<float>() + e * A, A);
      s.logp.push_back(GaussianLogProb(torch::from_blob(raw.data(), {A}), o.mean[e], o.log_std).item<float>());
      s.value.push_back(o.value.data_ptr<float>()[e]);
    }
    return res;
  }

  // Validates one query and fills its CP input rows (N x 4) and selection.
  absl::Status PrepareQuery(const geometry::Points& pts, const std::vector<uint8_t>& mask, float* buf,
                            std::vector<int32_t>* sel) const {
    if (pts.empty()) return absl::InvalidArgumentError("points: empty");
    if (!mask.empty() && mask.size() != pts.size())
      return absl::InvalidArgumentError(
          absl::StrCat("mask: has ", mask.size(), " entries, points has ", pts.size()));
    for (size_t i = 0; i < pts.size(); ++i)
      if (!pts[i].allFinite()) return absl::InvalidArgumentError(absl::StrCat("points[", i, "]: not finite"));
    const int N = cfg.observation.object_points;
    const int n = static_cast<int>(pts.size());
    sel->clear();
    if (n >= N) {
      *sel = FarthestPointIndices(pts, N);
    } else {
      for (int i = 0; i < N; ++i) sel->push_back(i % n);
    }
    for (int i = 0; i < N; ++i) {
      const auto& p = pts[(*sel)[i]];
      buf[i * 4] = p.x(); buf[i * 4 + 1] = p.y(); buf[i * 4 + 2] = p.z();
      buf[i * 4 + 3] = mask.empty() ? 1.f : (mask[(*sel)[i]] ? 1.f : 0.f);
    }
    return absl::OkStatus();
  }

  // Maps the N sampled scores back to every input point.
  std::vector<float> ScatterScores(const geometry::Points& pts, const std::vector<uint8_t>& mask,
                                   const std::vector<int32_t>& sel, const float* sc) const {
    const int N = cfg.observation.object_points;
    const int n = static_cast<int>(pts.size());
    std::vector<float> scores(n);
    if (n >= N) {
      // Each input point takes the score of its nearest sampled point.
      for (int i = 0; i < n; ++i) {
        float best = std::numeric_limits<float>::max();
        int bi = 0;
        for (int j = 0; j < N; ++j) {
          const float d = (pts[i] - pts[sel[j]]).squaredNorm();
          if (d < best) { best = d; bi = j; }
        }
        scores[i] = sc[bi];
      }
    } else {
      for (int i = 0; i < n; ++i) scores[i] = sc[i];
    }
    if (!mask.empty())
      for (int i = 0; i < n; ++i) scores[i] *= mask[i] ? 1.f : 0.f;
    return scores;
  }

  absl::StatusOr<std::vector<float>> QueryMap(const geometry::Points& pts, const std::vector<uint8_t>& mask) {
    MapQuery q;
    q.points = &pts;
    q.mask = &mask;
    auto r = QueryMaps({q});
    return std::move(r[0]);
  }

  std::vector<absl::StatusOr<std::vector<float>>> QueryMaps(const std::vector<MapQuery>& qs) {
    static const std::vector<uint8_t> kNoMask;
    const int N = cfg.observation.object_points;
    std::vector<absl::StatusOr<std::vector<float>>> res(qs.size(), absl::UnknownError("not run"));
    std::vector<std::vector<int32_t>> sels(qs.size());
    std::vector<int> rows;  // query index of each batch row
    std::vector<float> buf;
    std::vector<float> one(static_cast<size_t>(N) * 4);
    for (size_t q = 0; q < qs.size(); ++q) {
      if (qs[q].points == nullptr) {
        res[q] = absl::InvalidArgumentError("points: missing");
        continue;
      }
      const std::vector<uint8_t>& mask = qs[q].mask ? *qs[q].mask : kNoMask;
      absl::Status st = PrepareQuery(*qs[q].points, mask, one.data(), &sels[q]);
      if (!st.ok()) {
        res[q] = st;
        continue;
      }
      buf.insert(buf.end(), one.begin(), one.end());
      rows.push_back(static_cast<int>(q));
    }
    if (rows.empty()) return res;
    torch::Tensor out;
    {
      torch::NoGradGuard ng;
      cp->eval();
      out = cp->forward(FromVec(buf, {static_cast<int64_t>(rows.size()), N, 4}).to(device))
                .to(torch::kCPU)
                .contiguous();
    }
    const float* sc = out.data_ptr<float>();
    for (size_t r = 0; r < rows.size(); ++r) {
      const int q = rows[r];
      const std::vector<uint8_t>& mask = qs[q].mask ? *qs[q].mask : kNoMask;
      res[q] = ScatterScores(*qs[q].points, mask, sels[q], sc + r * N);
    }
    return res;
  }

  // ---- checkpoints ----
  absl::StatusOr<Sections> Serialize() const {
    Sections sec;
    sec["config"] = cfg.ToJson().dump();
    std::ostringstream rs;
    rs << rng;
    nlohmann::json meta = {{"iteration", iteration},   {"env_steps", env_steps},
                           {"model_version", model_version}, {"stage", static_cast<int>(stage)},
                           {"ppo_lr", ppo_lr},         {"hashes", hashes},
                           {"rng", rs.str()},          {"num_objects", objects.size()}};
    std::vector<std::string> ids;
    for (const auto& o : objects) ids.push_back(o.id);
    meta["object_ids"] = ids;
    sec["meta"] = meta.dump();
    torch::serialize::OutputArchive ar;
    torch::serialize::OutputArchive a1, a2, a3, a4;
    cp->save(a1);
    ac->save(a2);
    cp_opt->save(a3);
    ac_opt->save(a4);
    ar.write("cp", a1);
    ar.write("ac", a2);
    ar.write("cp_opt", a3);
    ar.write("ac_opt", a4);
    {
      auto gen = at::detail::getDefaultCPUGenerator();
      std::lock_guard<std::mutex> lock(gen.mutex());
      ar.write("torch_rng", gen.get_state());
    }
    std::ostringstream ts;
    ar.save_to(ts);
    sec["torch"] = ts.str();
    BinaryWriter bw;
    bw.Pod<uint64_t>(buffers.size());
    for (const auto& b : buffers) {
      std::vector<float> flat;
      for (const auto& r : b.records())
        flat.insert(flat.end(), {r.position_in_part.x(), r.position_in_part.y(), r.position_in_part.z(), r.reward});
      bw.Vec(flat);
    }
    sec["buffers"] = bw.data();
    BinaryWriter mw;
    mw.Pod<uint64_t>(maps.size());
    for (const auto& m : maps) mw.Vec(m);
    sec["maps"] = mw.data();
    BinaryWriter sw;
    sw.Pod<uint64_t>(slots.size());
    for (const auto& [id, s] : slots) {
      sw.Pod(id); sw.Pod(s.object); sw.Pod<uint8_t>(s.recording); sw.Pod<uint8_t>(s.waiting);
      sw.Pod(s.success_ema); sw.Pod(s.count);
      sw.Vec(s.cloud); sw.Vec(s.state); sw.Vec(s.action); sw.Vec(s.mean); sw.Vec(s.logp); sw.Vec(s.value);
      sw.Vec(s.reward); sw.Vec(s.done);
    }
    sec["slots"] = sw.data();
    return sec;
  }

  // Checks that `sec` has `sections` and that its configuration equals this
  // trainer's, except for settings that may differ on load: placement,
  // threads, chunking (float summation order only), checkpoint retention and
  // `more_ppo_exclusions`. Returns the parsed "meta" section.
  absl::StatusOr<nlohmann::json> CheckCheckpoint(const Sections& sec, const std::string& path,
                                                 std::initializer_list<const char*> sections,
                                                 std::initializer_list<const char*> more_ppo_exclusions) const {
    for (const char* k : sections)
      if (!sec.count(k)) return absl::DataLossError(absl::StrCat(path, ": missing section \"", k, "\""));
    nlohmann::json fc = nlohmann::json::parse(sec.at("config"), nullptr, false);
    nlohmann::json meta = nlohmann::json::parse(sec.at("meta"), nullptr, false);
    if (fc.is_discarded() || meta.is_discarded()) return absl::DataLossError(absl::StrCat(path, ": bad JSON section"));
    nlohmann::json mine = cfg.ToJson();
    for (nlohmann::json* j : {&fc, &mine}) {
      for (const char* k : {"threads", "device", "checkpoint"}) j->erase(k);
      if (j->contains("ppo") && (*j)["ppo"].is_object()) {
        for (const char* k : {"act_chunk", "micro_batch"}) (*j)["ppo"].erase(k);
        for (const char* k : more_ppo_exclusions) (*j)["ppo"].erase(k);
      }
    }
    if (fc != mine) {
      std::string key = "?";
      for (auto it = mine.begin(); it != mine.end(); ++it)
        if (!fc.contains(it.key()) || fc[it.key()] != it.value()) { key = it.key(); break; }
      return absl::FailedPreconditionError(
          absl::StrCat(path, ": configuration differs from this trainer's (first at \"", key, "\")"));
    }
    return meta;
  }

  absl::Status Deserialize(const Sections& sec, const std::string& path) {
    auto checked = CheckCheckpoint(sec, path, {"config", "meta", "torch", "buffers", "maps", "slots"}, {});
    if (!checked.ok()) return checked.status();
    nlohmann::json& meta = *checked;
    if (!meta.contains("hashes") || meta["hashes"].get<std::vector<std::string>>() != hashes)
      return absl::FailedPreconditionError(absl::StrCat(path, ": catalogue hashes differ from this trainer's"));
    if (meta.value("num_objects", size_t{0}) != objects.size())
      return absl::FailedPreconditionError(absl::StrCat(path, ": object count differs"));
    // Binary sections.
    std::vector<ContactBuffer> nb;
    {
      BinaryReader r(sec.at("buffers"), path + " buffers");
      uint64_t n = 0;
      absl::Status st = r.Pod(&n);
      if (!st.ok()) return st;
      if (n != objects.size()) return absl::DataLossError(absl::StrCat(path, ": buffer count mismatch"));
      for (uint64_t i = 0; i < n; ++i) {
        ContactBuffer b(cfg.contact_buffer.capacity);
        std::vector<float> flat;
        if (!(st = r.Vec(&flat)).ok()) return st;
        if (flat.size() % 4 != 0 || static_cast<int>(flat.size() / 4) > b.capacity())
          return absl::DataLossError(absl::StrCat(path, ": buffer ", i, " has a bad size"));
        for (size_t k = 0; k < flat.size(); k += 4)
          b.mutable_records().push_back({Eigen::Vector3f(flat[k], flat[k + 1], flat[k + 2]), flat[k + 3]});
        nb.push_back(std::move(b));
      }
    }
    std::vector<std::vector<float>> nm;
    {
      BinaryReader r(sec.at("maps"), path + " maps");
      uint64_t n = 0;
      absl::Status st = r.Pod(&n);
      if (!st.ok()) return st;
      if (n != objects.size()) return absl::DataLossError(absl::StrCat(path, ": map count mismatch"));
      nm.resize(n);
      for (uint64_t i = 0; i < n; ++i)
        if (!(st = r.Vec(&nm[i])).ok()) return st;
    }
    std::map<int32_t, Slot> ns;
    {
      BinaryReader r(sec.at("slots"), path + " slots");
      uint64_t n = 0;
      absl::Status st = r.Pod(&n);
      if (!st.ok()) return st;
      for (uint64_t i = 0; i < n; ++i) {
        int32_t id;
        Slot s;
        uint8_t rec = 0, wait = 0;
        for (absl::Status x : {r.Pod(&id), r.Pod(&s.object), r.Pod(&rec), r.Pod(&wait), r.Pod(&s.success_ema),
                               r.Pod(&s.count), r.Vec(&s.cloud), r.Vec(&s.state), r.Vec(&s.action), r.Vec(&s.mean),
                               r.Vec(&s.logp), r.Vec(&s.value), r.Vec(&s.reward), r.Vec(&s.done)})
          if (!x.ok()) return x;
        if (s.object < 0 || s.object >= static_cast<int>(objects.size()))
          return absl::DataLossError(absl::StrCat(path, ": slot ", id, " has a bad object index"));
        s.recording = rec;
        s.waiting = wait;
        ns[id] = std::move(s);
      }
    }
    // Torch state into fresh modules; commit only when everything loaded.
    ContactPredictor ncp(cfg.contact_predictor);
    ActorCritic nac(cfg.actor_critic, P, S);
    torch::serialize::InputArchive ar;
    const std::string& tb = sec.at("torch");
    ar.load_from(tb.data(), tb.size(), device);
    torch::serialize::InputArchive a1, a2, a3, a4;
    ar.read("cp", a1);
    ar.read("ac", a2);
    ar.read("cp_opt", a3);
    ar.read("ac_opt", a4);
    ncp->load(a1);
    nac->load(a2);
    ncp->to(device);
    nac->to(device);
    auto ncp_opt = std::make_unique<torch::optim::Adam>(
        ncp->parameters(), torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
    auto nac_opt = std::make_unique<torch::optim::Adam>(nac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
    ncp_opt->load(a3);
    nac_opt->load(a4);
    torch::Tensor gen_state;
    ar.read("torch_rng", gen_state);
    std::mt19937_64 nrng;
    std::istringstream rs(meta["rng"].get<std::string>());
    rs >> nrng;
    if (rs.fail()) return absl::DataLossError(absl::StrCat(path, ": bad RNG state"));
    // Commit.
    cp = ncp; ac = nac; cp_opt = std::move(ncp_opt); ac_opt = std::move(nac_opt);
    ppo_lr = meta["ppo_lr"].get<double>();
    for (auto& g : ac_opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(ppo_lr);
    buffers = std::move(nb); maps = std::move(nm); slots = std::move(ns); rng = nrng;
    iteration = meta["iteration"].get<int64_t>();
    env_steps = meta["env_steps"].get<int64_t>();
    model_version = meta["model_version"].get<int64_t>();
    stage = static_cast<Stage>(meta["stage"].get<int>());
    {
      auto gen = at::detail::getDefaultCPUGenerator();
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(gen_state);
    }
    return absl::OkStatus();
  }

  // Networks only (for evaluation on other objects): the checkpoint's
  // configuration must equal this trainer's (same exclusions as Deserialize);
  // its objects and catalogue hashes may differ. Loads the CP and the
  // actor-critic, the stage and the counters, recomputes this trainer's maps;
  // buffers, slots, optimisers and RNG states keep their fresh values.
  absl::Status DeserializePolicy(const Sections& sec, const std::string& path) {
    auto checked = CheckCheckpoint(sec, path, {"config", "meta", "torch"}, {"num_envs"});
    if (!checked.ok()) return checked.status();
    nlohmann::json& meta = *checked;
    ContactPredictor ncp(cfg.contact_predictor);
    ActorCritic nac(cfg.actor_critic, P, S);
    torch::serialize::InputArchive ar;
    const std::string& tb = sec.at("torch");
    ar.load_from(tb.data(), tb.size(), device);
    torch::serialize::InputArchive a1, a2;
    ar.read("cp", a1);
    ar.read("ac", a2);
    ncp->load(a1);
    nac->load(a2);
    ncp->to(device);
    nac->to(device);
    cp = ncp; ac = nac;
    cp_opt = std::make_unique<torch::optim::Adam>(
        cp->parameters(), torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
    ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
    slots.clear();
    iteration = meta.value("iteration", int64_t{0});
    env_steps = meta.value("env_steps", int64_t{0});
    stage = static_cast<Stage>(meta.value("stage", 0));
    RefreshMaps();
    model_version = meta.value("model_version", int64_t{0});
    return absl::OkStatus();
  }
};

#define E2_TORCH_GUARD_BEGIN try {
#define E2_TORCH_GUARD_END(where_)                                                 \
  }                                                                                \
  catch (const std::exception& ex) {                                               \
    return absl::InternalError(absl::StrCat(where_, ": ", ex.what()));             \
  }

Trainer::Trainer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Trainer::~Trainer() = default;

absl::StatusOr<std::unique_ptr<Trainer>> Trainer::Create(const LearnerConfig& config, std::vector<ObjectInfo> objects,
                                                         FingerClouds fingers,
                                                         std::vector<std::string> catalogue_hashes) {
  absl::Status st = config.Validate();
  if (!st.ok()) return st;
  if (config.actor_critic.action_dim != 11)
    return absl::InvalidArgumentError(absl::StrCat("actor_critic.action_dim: the trainer needs 11, got ",
                                                   config.actor_critic.action_dim));
  if (objects.empty()) return absl::InvalidArgumentError("objects: empty");
  const int fp = config.observation.finger_points;
  if (static_cast<int>(fingers.finger1.size()) != fp || static_cast<int>(fingers.finger2.size()) != fp)
    return absl::InvalidArgumentError(absl::StrCat("fingers: need ", fp, " points per finger, got ",
                                                   fingers.finger1.size(), " and ", fingers.finger2.size()));
  auto impl = std::make_unique<Impl>();
  Impl& m = *impl;
  m.cfg = config;
  for (size_t i = 0; i < objects.size(); ++i) {
    auto p = PrepareObject(objects[i].cloud, objects[i].part_in_object_closed, config.observation.object_points);
    if (!p.ok()) return absl::InvalidArgumentError(absl::StrCat("objects[", i, "].", p.status().message()));
    if (config.variant.multi_task && (objects[i].task_index < 0 || objects[i].task_index >= config.variant.num_tasks))
      return absl::InvalidArgumentError(absl::StrCat("objects[", i, "].task_index: must be in [0, ",
                                                     config.variant.num_tasks, ")"));
    m.prepared.push_back(std::move(*p));
    objects[i].cloud = {};  // the prepared copy is all we keep
  }
  m.objects = std::move(objects);
  m.fingers = std::move(fingers);
  m.hashes = std::move(catalogue_hashes);
  m.P = config.observation.object_points + 2 * fp;
  m.S = config.PolicyStateDim();
  m.cloud_row = static_cast<int64_t>(m.P) * 6;
  m.stage = config.variant.mode == "no_cp" ? Stage::kNoCp
            : config.variant.mode == "two_stage" ? Stage::kTwoStageRl
                                                 : Stage::kEndToEnd;
  m.rng.seed(config.seed ^ 0x9E3779B97F4A7C15ull);
  E2_TORCH_GUARD_BEGIN
  m.device = torch::Device(config.device);
  if (m.device.is_cuda() && !torch::cuda::is_available())
    return absl::FailedPreconditionError(absl::StrCat("device: \"", config.device,
                                                      "\" requested but this LibTorch has no usable CUDA"));
  torch::set_num_threads(config.threads);
  torch::manual_seed(config.seed);
  m.BuildNetworks();
  m.buffers.assign(m.objects.size(), ContactBuffer(config.contact_buffer.capacity));
  m.maps.assign(m.objects.size(), std::vector<float>(config.observation.object_points, 0.f));
  m.RefreshMaps();
  m.model_version = 0;
  E2_TORCH_GUARD_END("Trainer::Create")
  return std::unique_ptr<Trainer>(new Trainer(std::move(impl)));
}

absl::StatusOr<ActResult> Trainer::Act(const StepBatch& batch, ActMode mode) {
  E2_TORCH_GUARD_BEGIN
  return impl_->Act(batch, mode);
  E2_TORCH_GUARD_END("Trainer::Act")
}
bool Trainer::ReadyForUpdate() const { return impl_->Ready(); }
absl::StatusOr<UpdateResult> Trainer::Update() {
  E2_TORCH_GUARD_BEGIN
  return impl_->Update();
  E2_TORCH_GUARD_END("Trainer::Update")
}
// A dropped slot loses its segment but keeps its object and success EMA: the
// hub drops every slot it (re)assigns, and the success rate of an object must
// survive a worker restart or a server resume. The slot rejoins recording the
// next time the iteration is fresh (or at the next Update).
void Trainer::DropSlots(const std::vector<int32_t>& ids) {
  for (int32_t id : ids) {
    auto it = impl_->slots.find(id);
    if (it == impl_->slots.end()) continue;
    it->second.ClearSegment();
    it->second.recording = false;
  }
}
void Trainer::RestartAllSlots() {
  std::vector<int32_t> ids;
  for (const auto& [id, s] : impl_->slots) ids.push_back(id);
  DropSlots(ids);
}
absl::StatusOr<std::vector<float>> Trainer::ObjectMap(int o) const {
  if (o < 0 || o >= num_objects())
    return absl::InvalidArgumentError(absl::StrCat("object: must be in [0, ", num_objects(), "), got ", o));
  return impl_->maps[o];
}
absl::StatusOr<PreparedObject> Trainer::ObjectPoints(int o) const {
  if (o < 0 || o >= num_objects())
    return absl::InvalidArgumentError(absl::StrCat("object: must be in [0, ", num_objects(), "), got ", o));
  return impl_->prepared[o];
}
absl::StatusOr<std::vector<float>> Trainer::QueryMap(const geometry::Points& points,
                                                     const std::vector<uint8_t>& mask) {
  E2_TORCH_GUARD_BEGIN
  return impl_->QueryMap(points, mask);
  E2_TORCH_GUARD_END("Trainer::QueryMap")
}
std::vector<absl::StatusOr<std::vector<float>>> Trainer::QueryMaps(const std::vector<MapQuery>& queries) {
  try {
    return impl_->QueryMaps(queries);
  } catch (const std::exception& e) {
    return std::vector<absl::StatusOr<std::vector<float>>>(
        queries.size(), absl::InternalError(absl::StrCat("Trainer::QueryMaps: ", e.what())));
  }
}
std::vector<BufferFill> Trainer::ObjectBufferFill() const {
  std::vector<BufferFill> out;
  for (const auto& b : impl_->buffers) out.push_back({static_cast<int>(b.size()), b.capacity()});
  return out;
}
void Trainer::SetStage(Stage s) { impl_->stage = s; }
Stage Trainer::stage() const { return impl_->stage; }
absl::StatusOr<double> Trainer::TrainCpRounds(int rounds, bool ignore_gate) {
  E2_TORCH_GUARD_BEGIN
  if (rounds < 0) return absl::InvalidArgumentError("rounds: must be >= 0");
  if (!ignore_gate && impl_->MeanSuccess() <= impl_->cfg.cp_training.success_gate) return 0.0;
  double l = 0;
  int steps = 0;
  for (int r = 0; r < rounds; ++r) {
    auto [lr_, st_] = impl_->TrainCpOnce();
    l += lr_ * st_;
    steps += st_;
  }
  if (rounds > 0) impl_->RefreshMaps();
  return steps ? l / steps : 0.0;
  E2_TORCH_GUARD_END("Trainer::TrainCpRounds")
}
std::vector<float> Trainer::ObjectSuccessRates() const { return impl_->SuccessRates(); }
int64_t Trainer::iteration() const { return impl_->iteration; }
int64_t Trainer::policy_version() const { return impl_->iteration; }
int64_t Trainer::env_steps() const { return impl_->env_steps; }
int64_t Trainer::model_version() const { return impl_->model_version; }
const LearnerConfig& Trainer::config() const { return impl_->cfg; }
int Trainer::num_objects() const { return static_cast<int>(impl_->objects.size()); }
int Trainer::action_dim() const { return impl_->A; }
int Trainer::PolicyStateDim() const { return impl_->S; }
double Trainer::PolicyForwardFlops() const { return impl_->ac->ForwardFlopsPerSample(); }
double Trainer::CpForwardFlops() const { return impl_->cp->ForwardFlops(impl_->cfg.observation.object_points); }

absl::Status Trainer::Save(const std::string& path) const {
  E2_TORCH_GUARD_BEGIN
  auto sec = impl_->Serialize();
  if (!sec.ok()) return sec.status();
  return WriteCheckpointFile(path, *sec);
  E2_TORCH_GUARD_END("Trainer::Save")
}

absl::Status Trainer::Load(const std::string& path) {
  auto sec = ReadCheckpointFile(path);
  if (!sec.ok()) return sec.status();
  E2_TORCH_GUARD_BEGIN
  return impl_->Deserialize(*sec, path);
  E2_TORCH_GUARD_END(absl::StrCat("Trainer::Load ", path))
}

absl::Status Trainer::LoadPolicy(const std::string& path) {
  auto sec = ReadCheckpointFile(path);
  if (!sec.ok()) return sec.status();
  E2_TORCH_GUARD_BEGIN
  return impl_->DeserializePolicy(*sec, path);
  E2_TORCH_GUARD_END(absl::StrCat("Trainer::LoadPolicy ", path))
}

absl::StatusOr<std::string> Trainer::SaveToDirectory(const std::string& dir) const {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  const std::string path = (std::filesystem::path(dir) / CheckpointFileName(impl_->iteration)).string();
  absl::Status st = Save(path);
  if (!st.ok()) return st;
  st = PruneCheckpoints(dir, impl_->cfg.checkpoint.keep_last);
  if (!st.ok()) return st;
  return path;
}

absl::StatusOr<LoadReport> Trainer::LoadLatest(const std::string& dir) {
  LoadReport rep;
  for (const std::string& f : ListCheckpoints(dir)) {
    absl::Status st = Load(f);
    if (st.ok()) {
      rep.path = f;
      return rep;
    }
    rep.skipped.push_back(absl::StrCat(f, ": ", st.message()));
    std::fprintf(stderr, "e2eaff learner: skipping checkpoint %s: %s\n", f.c_str(), std::string(st.message()).c_str());
  }
  std::string msg = absl::StrCat("no valid checkpoint in ", dir);
  for (const auto& s : rep.skipped) absl::StrAppend(&msg, "; ", s);
  return absl::NotFoundError(msg);
}

}  // namespace e2eaff::learner
