#include "learner/trainer.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <set>

#include <malloc.h>
#include <time.h>

#include "absl/strings/str_cat.h"
#include "learner/point_ops.h"
#include "learner/ppo.h"
#include "learner/trainer_impl.h"

namespace e2eaff::learner {
namespace {

template <typename T>
void Append(std::vector<T>* v, const T* p, size_t n) { v->insert(v->end(), p, p + n); }

}  // namespace

// LibTorch allocates every activation of a PPO step afresh (tens of MB per
// minibatch on the small preset). Above glibc's mmap threshold each one is a
// fresh mapping whose pages fault in zeroed and go back to the kernel on
// free; measured, that made a PPO minibatch 2-10x slower than the same work
// on reused memory (docs/PERFORMANCE_learner.md "Allocator"). Keep freed
// memory in the heap instead: the process's footprint stays at its peak.
// Present when the BLAS behind LibTorch is OpenBLAS (Debian's default).
extern "C" void openblas_set_num_threads(int) __attribute__((weak));

namespace {
// The learner's parallelism is LibTorch's intra-op threads (cfg.threads,
// cfg.update_threads); OpenBLAS's own pool on top of them, called from the
// acting and the update thread at once, oversubscribes the cores. Every
// figure in docs/ was measured with OPENBLAS_NUM_THREADS=1: make that the
// default when the user set neither it nor OMP_NUM_THREADS.
void DefaultBlasToOneThread() {
  static const bool done = [] {
    if (std::getenv("OPENBLAS_NUM_THREADS") == nullptr && std::getenv("OMP_NUM_THREADS") == nullptr &&
        openblas_set_num_threads != nullptr)
      openblas_set_num_threads(1);
    return true;
  }();
  (void)done;
}
}  // namespace

void RetainFreedHeapMemory() {
  static const bool done = [] {
    mallopt(M_MMAP_THRESHOLD, 1 << 30);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    mallopt(M_TOP_PAD, 64 << 20);
    return true;
  }();
  (void)done;
}


const char* StageName(Stage s) {
  switch (s) {
    case Stage::kEndToEnd: return "end_to_end";
    case Stage::kNoCp: return "no_cp";
    case Stage::kTwoStageRl: return "two_stage_rl";
    case Stage::kTwoStageFinetune: return "two_stage_finetune";
  }
  return "?";
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

torch::Tensor FromVec(const std::vector<float>& v, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat).clone();
}

bool Trainer::Impl::AffOn() const {
  return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.affordance_channel;
}
bool Trainer::Impl::MpoOn() const {
  return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.use_mpo;
}
bool Trainer::Impl::MprOn() const {
  return (stage == Stage::kEndToEnd || stage == Stage::kTwoStageFinetune) && cfg.variant.use_mpr;
}

void Trainer::Impl::BuildNetworks() {
  cp_learn = ContactPredictor(cfg.contact_predictor);
  cp_learn->to(device);
  cp_opt = std::make_unique<torch::optim::Adam>(
      cp_learn->parameters(),
      torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
  ac = ActorCritic(cfg.actor_critic, P, S);
  ac->to(device);
  ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
  ppo_lr = cfg.ppo.lr;
  actor = ActorCritic(cfg.actor_critic, P, S);
  actor->to(device);
  {
    // The replicas' initial values are never used: torch's generator is put
    // back, so a run draws the same numbers whatever micro_batch_threads is.
    at::Generator generator = at::detail::getDefaultCPUGenerator();
    at::Tensor state;
    {
      std::lock_guard<std::mutex> lock(generator.mutex());
      state = generator.get_state();
    }
    ac_replicas.clear();
    for (int i = 1; i < cfg.ppo.micro_batch_threads; ++i) {
      ac_replicas.push_back(ActorCritic(cfg.actor_critic, P, S));
      ac_replicas.back()->to(device);
    }
    std::lock_guard<std::mutex> lock(generator.mutex());
    generator.set_state(state);
  }
  cp = ContactPredictor(cfg.contact_predictor);
  cp->to(device);
  demo_replay = cfg.variant.demo_replay_capacity > 0
                    ? std::make_unique<DemoReplay>(cfg.variant.demo_replay_capacity, P, S, A)
                    : nullptr;
  SyncActingSide();
}

// Copies parameters and buffers (BatchNorm statistics) by name.
void CopyValuesOf(torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard ng;
  auto src_p = from.named_parameters(), dst_p = to.named_parameters();
  for (auto& kv : src_p) dst_p[kv.key()].copy_(kv.value());
  auto src_b = from.named_buffers(), dst_b = to.named_buffers();
  for (auto& kv : src_b) dst_b[kv.key()].copy_(kv.value());
}

void Trainer::Impl::SyncActingSide() {
  CopyValuesOf(*ac, *actor);
  CopyValuesOf(*cp_learn, *cp);
}

ObservationSwitches Trainer::Impl::Switches(int object) const {
  ObservationSwitches sw;
  sw.affordance_channel = AffOn();
  sw.mpo = MpoOn();
  if (cfg.variant.multi_task) {
    sw.num_tasks = cfg.variant.num_tasks;
    sw.task_index = objects[object].task_index;
  }
  if (cfg.observation.episode_progress_steps > 0) sw.progress_dim = cfg.ProgressDim();
  return sw;
}

Eigen::Vector3f Trainer::Impl::Assemble(int object, const EnvState& st, float* cloud, float* state) const {
  return AssembleObservation(cfg.observation, prepared[object], maps[object], fingers.finger1, fingers.finger2, st,
                             Switches(object), cloud, state);
}

// Policy forward (no grad) over rows; results on CPU.
PolicyOut Trainer::Impl::Forward(ActorCritic& net, const torch::Tensor& cloud, const torch::Tensor& state) const {
  torch::NoGradGuard ng;
  net->eval();
  const int64_t R = cloud.size(0);
  const int64_t chunk = cfg.ppo.act_chunk > 0 ? cfg.ppo.act_chunk : std::max<int64_t>(R, 1);
  std::vector<torch::Tensor> means, values;
  torch::Tensor log_std;
  for (int64_t b = 0; b < R; b += chunk) {
    const int64_t n = std::min(chunk, R - b);
    PolicyOut o = net->Evaluate(cloud.narrow(0, b, n).to(device), state.narrow(0, b, n).to(device));
    means.push_back(o.mean.to(torch::kCPU));
    values.push_back(o.value.to(torch::kCPU));
    log_std = o.log_std.detach().to(torch::kCPU).clone();
  }
  if (R == 0) return {torch::zeros({0, A}), net->named_parameters()["log_std"].detach().to(torch::kCPU), torch::zeros({0}), {}};
  return {torch::cat(means).contiguous(), log_std.contiguous(), torch::cat(values).contiguous(), {}};
}

std::vector<float> Trainer::Impl::SuccessRates() const {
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

double Trainer::Impl::MeanSuccess() const {
  std::vector<float> r = SuccessRates();
  std::set<int> with;
  for (const auto& [id, s] : slots) with.insert(s.object);
  if (with.empty()) return 0.0;
  double m = 0;
  for (int o : with) m += r[o];
  return m / with.size();
}

// Samples actions for rows (given in order) and fills out.
void Trainer::Impl::Sample(const PolicyOut& o, int64_t row, bool deterministic, float* raw) {
  const float* m = o.mean.data_ptr<float>() + row * A;
  const float* ls = o.log_std.data_ptr<float>();
  std::normal_distribution<float> nd(0.f, 1.f);
  for (int a = 0; a < A; ++a) raw[a] = deterministic ? m[a] : m[a] + std::exp(ls[a]) * nd(rng);
}

void Trainer::Impl::Emit(const float* raw, std::array<float, 11>* out) const {
  for (int a = 0; a < A; ++a) (*out)[a] = cfg.ppo.clip_actions ? std::min(1.f, std::max(-1.f, raw[a])) : raw[a];
}

ActResult Trainer::Impl::Release(const PendingUpdate& u, ActorCritic& net) {
  const GatheredRollout& g = u.rollout;
  PolicyOut o = Forward(net, FromVec(g.next_cloud, {g.envs, P, 6}), FromVec(g.next_state, {g.envs, S}));
  ActResult ar;
  std::vector<float> raw(A);
  for (int64_t e = 0; e < g.envs; ++e) {
    SlotRecord& s = slots[g.slot_ids[e]];
    Sample(o, e, false, raw.data());
    std::array<float, 11> a{};
    Emit(raw.data(), &a);
    ar.slot.push_back(g.slot_ids[e]);
    ar.acted.push_back(1);
    ar.actions.push_back(a);
    ar.total_reward.push_back(0.f);
    ar.mpr.push_back(0.f);
    Append(&s.action, raw.data(), A);
    Append(&s.mean, o.mean.data_ptr<float>() + e * A, A);
    Append(&s.log_std, o.log_std.data_ptr<float>(), A);
    s.logp.push_back(GaussianLogProbRow(raw.data(), o.mean.data_ptr<float>() + e * A, o.log_std.data_ptr<float>(), A));
    s.value.push_back(o.value.data_ptr<float>()[e]);
    s.version.push_back(iteration);
  }
  return ar;
}

absl::Status Trainer::Impl::Validate(const StepBatch& batch, bool train) const {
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
    if (e.has_scripted_action)
      for (int a = 0; a < A; ++a)
        if (!(std::fabs(e.scripted_action[a]) <= 1.f))
          return absl::InvalidArgumentError(absl::StrCat(w, ".scripted_action[", a, "]: must be finite in [-1, 1]"));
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

absl::StatusOr<ActResult> Trainer::Impl::Act(const StepBatch& batch, ActMode mode) {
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
  const auto t_assemble = std::chrono::steady_clock::now();
  const double cpu0 = ThreadCpuSeconds();
  std::vector<float> cloud(R * cloud_row), state(R * S);
  std::vector<Eigen::Vector3f> mp(B);
  for (int64_t i = 0; i < B; ++i) {
    const EnvStep& e = batch.envs[i];
    mp[i] = Assemble(e.object, e.now, &cloud[i * cloud_row], &state[i * S]);
    if (term_row[i] >= 0) Assemble(e.object, e.terminal, &cloud[term_row[i] * cloud_row], &state[term_row[i] * S]);
  }
  const auto t_forward = std::chrono::steady_clock::now();
  PolicyOut out = Forward(actor, FromVec(cloud, {R, P, 6}), FromVec(state, {R, S}));
  if (train) {
    assemble_seconds += std::chrono::duration<double>(t_forward - t_assemble).count();
    act_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_forward).count();
    act_cpu_seconds += ThreadCpuSeconds() - cpu0;
  }
  const float* val = out.value.data_ptr<float>();
  ActResult res;
  res.slot.resize(B); res.acted.assign(B, 0); res.actions.assign(B, {}); res.total_reward.assign(B, 0.f);
  res.mpr.assign(B, 0.f);
  std::vector<float> raw(A);
  const bool any_step_success = cfg.cp_training.success_signal != "final_step";
  const bool moved_counts = cfg.cp_training.success_signal == "moved";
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
      SlotRecord s;
      s.object = e.object;
      s.recording = fresh;
      it = slots.emplace(e.slot, std::move(s)).first;
    } else if (!it->second.recording && fresh) {
      it->second.ClearSegment();  // a dropped (dormant) slot rejoins like a new one
      it->second.recording = true;
    }
    it->second.dormant = false;  // it reports again: a joiner from here on
    SlotRecord& s = it->second;
    if (outcome) {
      for (const auto& c : e.contacts_in_part)
        buffers[e.object].Add({c, e.task_reward}, cfg.contact_buffer.eviction, rng);
      s.episode_succeeded = s.episode_succeeded || e.success ||
                            (moved_counts && e.part_displacement > cfg.cp_training.moved_threshold);
      if (e.done && !e.from_demo) {
        const bool hit = any_step_success ? s.episode_succeeded : e.success;
        const float k = cfg.cp_training.success_ema;
        s.success_ema = k * s.success_ema + (1.f - k) * (hit ? 1.f : 0.f);
      }
      if (e.done) s.episode_succeeded = false;
      if (s.recording && s.PendingOpen(A)) {
        float r = cfg.ppo.reward_scale * res.total_reward[i];  // the critic's units (PpoConfig::reward_scale)
        task_reward_sum += res.total_reward[i];
        task_reward_rows++;
        if (e.done && e.timeout && cfg.ppo.bootstrap_timeouts)
          r += cfg.ppo.gamma * (term_row[i] >= 0 ? val[term_row[i]] : s.value.back());
        s.reward.push_back(r);
        s.done.push_back(e.done ? 1.f : 0.f);
        // During the warm start a scripted sample's action is the script's
        // label (applied or not); its row keeps the policy's mean, log_std
        // and logp, which PPO does not use for it. After it (bc_aux_coef) the
        // policy acted and the label is kept beside its action.
        const bool aux = e.has_scripted_action && !e.script_applied && iteration >= cfg.variant.warm_start_iterations;
        s.scripted.push_back(e.has_scripted_action && !aux ? 1.f : 0.f);
        s.labelled.push_back(aux ? 1.f : 0.f);
        if (aux) {
          s.label.insert(s.label.end(), e.scripted_action.begin(), e.scripted_action.begin() + A);
        } else {
          s.label.insert(s.label.end(), A, 0.f);
        }
        if (e.has_scripted_action && !aux)
          std::copy(e.scripted_action.begin(), e.scripted_action.begin() + A, s.action.begin() + s.count * A);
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
      Append(&s.log_std, out.log_std.data_ptr<float>(), A);
      s.logp.push_back(GaussianLogProbRow(raw.data(), out.mean.data_ptr<float>() + i * A, out.log_std.data_ptr<float>(), A));
      s.value.push_back(val[i]);
      s.version.push_back(iteration);
    }
  }
  return res;
}

bool Trainer::Impl::Ready() const {
  bool any = false;
  for (const auto& [id, s] : slots)
    if (s.recording) {
      if (!s.waiting) return false;
      any = true;
    }
  return any;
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
  RetainFreedHeapMemory();
  DefaultBlasToOneThread();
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
  m.learn_rng.seed(config.seed ^ 0xD1B54A32D192ED03ull);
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
bool Trainer::ReadyForUpdate() const { return impl_->pending == nullptr && impl_->Ready(); }
absl::StatusOr<UpdateResult> Trainer::Update() {
  E2_TORCH_GUARD_BEGIN
  return impl_->UpdateNow();
  E2_TORCH_GUARD_END("Trainer::Update")
}
absl::StatusOr<ActResult> Trainer::StartUpdate() {
  E2_TORCH_GUARD_BEGIN
  return impl_->StartOverlapped();
  E2_TORCH_GUARD_END("Trainer::StartUpdate")
}
bool Trainer::UpdateInFlight() const { return impl_->pending != nullptr; }
bool Trainer::UpdateFinished() const { return impl_->UpdateFinished(); }
absl::StatusOr<UpdateResult> Trainer::FinishUpdate() {
  E2_TORCH_GUARD_BEGIN
  return impl_->Finish();
  E2_TORCH_GUARD_END("Trainer::FinishUpdate")
}
void Trainer::SetUpdateDoneCallback(std::function<void()> callback) {
  impl_->Quiesce();
  std::lock_guard<std::mutex> lock(impl_->callback_mu);  // waits for a call in progress
  impl_->on_update_done = std::move(callback);
}
// A dropped slot loses its segment but keeps its object and success EMA: the
// hub drops every slot it (re)assigns, and the success rate of an object must
// survive a worker restart or a server resume. The slot rejoins recording the
// next time the iteration is fresh (or at the next update's snapshot). An
// update in flight is not affected: it trains on its snapshot.
void Trainer::DropSlots(const std::vector<int32_t>& ids) {
  for (int32_t id : ids) {
    auto it = impl_->slots.find(id);
    if (it == impl_->slots.end()) continue;
    it->second.ClearSegment();
    it->second.recording = false;
    it->second.dormant = true;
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
  MapQuery q;
  q.points = &points;
  q.mask = &mask;
  auto r = QueryMaps({q});
  return std::move(r[0]);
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
void Trainer::SetStage(Stage s) {
  impl_->Quiesce();
  impl_->stage = s;
}
Stage Trainer::stage() const { return impl_->stage; }
absl::StatusOr<double> Trainer::TrainCpRounds(int rounds, bool ignore_gate) {
  E2_TORCH_GUARD_BEGIN
  if (rounds < 0) return absl::InvalidArgumentError("rounds: must be >= 0");
  impl_->Quiesce();
  if (!ignore_gate && impl_->MeanSuccess() <= impl_->cfg.cp_training.success_gate) return 0.0;
  const std::vector<float> success = impl_->SuccessRates();
  double l = 0;
  int steps = 0;
  for (int r = 0; r < rounds; ++r) {
    auto [lr_, st_] = impl_->TrainCpOnce(impl_->buffers, success);
    l += lr_ * st_;
    steps += st_;
  }
  if (rounds > 0) {
    impl_->SyncActingSide();
    impl_->RefreshMaps();
  }
  return steps ? l / steps : 0.0;
  E2_TORCH_GUARD_END("Trainer::TrainCpRounds")
}
std::vector<float> Trainer::ObjectSuccessRates() const { return impl_->SuccessRates(); }
int64_t Trainer::iteration() const { return impl_->iteration; }
int64_t Trainer::policy_version() const { return impl_->iteration; }
bool Trainer::ScriptedActing() const {
  const VariantConfig& v = impl_->cfg.variant;
  return impl_->iteration < v.warm_start_iterations || (v.warm_start_iterations > 0 && v.bc_aux_coef > 0);
}
float Trainer::ScriptAppliedShare() const {
  const auto& v = impl_->cfg.variant;
  if (v.warm_start_iterations > 0 && impl_->iteration >= v.warm_start_iterations) return 0.f;  // labels only
  if (!v.warm_start_dagger || v.warm_start_iterations <= 0) return 1.f;
  return std::max(0.f, 1.f - static_cast<float>(impl_->iteration) / v.warm_start_iterations);
}
int64_t Trainer::env_steps() const { return impl_->env_steps; }
int64_t Trainer::model_version() const { return impl_->model_version; }
const LearnerConfig& Trainer::config() const { return impl_->cfg; }
int Trainer::num_objects() const { return static_cast<int>(impl_->objects.size()); }
int Trainer::action_dim() const { return impl_->A; }
int Trainer::PolicyStateDim() const { return impl_->S; }
double Trainer::PolicyForwardFlops() const { return impl_->actor->ForwardFlopsPerSample(); }
double Trainer::CpForwardFlops() const { return impl_->cp->ForwardFlops(impl_->cfg.observation.object_points); }

}  // namespace e2eaff::learner
