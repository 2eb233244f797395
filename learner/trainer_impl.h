// Trainer::Impl — the trainer's state, shared by its translation units
// (internal header, includes torch):
//   trainer.cc             facade, Create, acting (Act), slots
//   trainer_update.cc      the update: snapshot, PPO, CP training, maps,
//                          commit; the background update thread
//   trainer_checkpoint.cc  Save / Load / LoadPolicy
//   trainer_query.cc       affordance queries
//
// Two copies of each network. The acting side (`actor`, `cp`, `maps`) is
// what observations, actions, rewards and queries use; the learning side
// (`ac`, `cp_learn` and their optimisers) is what the update trains. An
// update reads a snapshot taken at StartUpdate and writes only the learning
// side and its own PendingUpdate, so it may run on the update thread while
// the caller keeps acting; Commit copies the learning side into the acting
// side. Outside an update both sides hold the same values.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <torch/torch.h>

#include "learner/checkpoint_file.h"
#include "learner/contact_buffer.h"
#include "learner/demo_replay.h"
#include "learner/networks.h"
#include "learner/rollout_storage.h"
#include "learner/trainer.h"

namespace e2eaff::learner {

const char* StageName(Stage s);
void CopyValuesOf(torch::nn::Module& from, torch::nn::Module& to);  // parameters + buffers
torch::Tensor FromVec(const std::vector<float>& v, std::vector<int64_t> shape);
double ThreadCpuSeconds();  // CLOCK_THREAD_CPUTIME_ID

// One update from its snapshot to its commit.
struct PendingUpdate {
  GatheredRollout rollout;
  Stage stage = Stage::kEndToEnd;
  int64_t iteration = 0;     // the committed iteration the update starts from
  bool train_cp = false;     // gate passed (or the two-stage switch) at the snapshot
  bool two_stage_switch = false;
  double mean_success = 0;
  double task_reward_sum = 0;           // the rollout's task rewards (no bootstraps), task units
  int64_t task_reward_rows = 0;
  std::vector<float> success;           // per object, at the snapshot
  std::vector<ContactBuffer> buffers;   // copies, only when train_cp
  bool release_at_start = false;        // overlapped: released by the acting policy
  // Results of Run (written by the update thread).
  absl::Status status;
  UpdateStats stats;
  std::vector<std::vector<float>> maps;  // new maps when the CP trained
  std::atomic<bool> finished{false};
};

struct Trainer::Impl {
  ~Impl();

  // ---- immutable after Create
  LearnerConfig cfg;
  std::vector<ObjectInfo> objects;
  std::vector<PreparedObject> prepared;
  FingerClouds fingers;
  std::vector<std::string> hashes;
  torch::Device device{torch::kCPU};
  int P = 0, S = 0, A = 11;
  int64_t cloud_row = 0;

  // ---- acting side (the caller's thread)
  ActorCritic actor{nullptr};
  ContactPredictor cp{nullptr};
  std::vector<ContactBuffer> buffers;
  std::vector<std::vector<float>> maps;
  std::map<int32_t, SlotRecord> slots;
  std::mt19937_64 rng;  // action noise, buffer eviction
  int64_t iteration = 0, env_steps = 0, model_version = 0;
  Stage stage = Stage::kEndToEnd;
  double act_seconds = 0, assemble_seconds = 0, act_cpu_seconds = 0;  // since the last commit
  // Task rewards (MPR included, timeout bootstraps and reward_scale not) of
  // the rows recorded since the last snapshot: UpdateStats::mean_reward.
  double task_reward_sum = 0;
  int64_t task_reward_rows = 0;

  // ---- learning side (the update's while one is in flight)
  ActorCritic ac{nullptr};
  std::unique_ptr<torch::optim::Adam> ac_opt;
  // variant.warm_start_weight_ema: the running average of ac's values during
  // the warm start (null before its first update and after its last).
  ActorCritic ac_weight_ema{nullptr};
  // ppo.eval_weight_ema: the running average of ac's values over the
  // updates (null before the first update with it on); never acts.
  ActorCritic ac_eval_ema{nullptr};
  // ppo.micro_batch_threads - 1 modules of ac's architecture for the
  // update's helper threads (PpoUpdate overwrites their values).
  std::vector<ActorCritic> ac_replicas;
  std::unique_ptr<DemoReplay> demo_replay;  // variant.demo_replay_capacity > 0
  double ppo_lr = 3e-4;
  ContactPredictor cp_learn{nullptr};
  std::unique_ptr<torch::optim::Adam> cp_opt;
  std::mt19937_64 learn_rng;  // minibatch permutations, CP augmentation and order

  // ---- the update in flight (StartUpdate .. FinishUpdate)
  std::unique_ptr<PendingUpdate> pending;
  std::atomic<bool> committed{false};  // pending was committed (by Quiesce), stats not yet collected
  std::function<void()> on_update_done;  // called and replaced under callback_mu
  std::mutex callback_mu;
  std::thread update_thread;
  std::mutex thread_mu;
  std::condition_variable thread_cv;
  bool thread_has_job = false, thread_exit = false;

  bool AffOn() const;
  bool MpoOn() const;
  bool MprOn() const;

  void BuildNetworks();
  void SyncActingSide();  // actor <- ac, cp <- cp_learn (values)
  ObservationSwitches Switches(int object) const;
  Eigen::Vector3f Assemble(int object, const EnvState& st, float* cloud, float* state) const;
  PolicyOut Forward(ActorCritic& net, const torch::Tensor& cloud, const torch::Tensor& state) const;
  std::vector<float> SuccessRates() const;
  double MeanSuccess() const;

  // Acting (trainer.cc).
  absl::Status Validate(const StepBatch& batch, bool train) const;
  absl::StatusOr<ActResult> Act(const StepBatch& batch, ActMode mode);
  bool Ready() const;
  void Sample(const PolicyOut& o, int64_t row, bool deterministic, float* raw);
  void Emit(const float* raw, std::array<float, 11>* out) const;
  // Opens each waiting slot's next transition with `net` (rows of s_H).
  ActResult Release(const PendingUpdate& u, ActorCritic& net);

  // The update (trainer_update.cc).
  absl::Status Snapshot(bool release_at_start);
  void Run(PendingUpdate& u);  // learning side only; any thread
  absl::StatusOr<UpdateStats> Commit();
  // variant.warm_start_weight_ema after a warm-start update; `last`: the
  // networks take the average (learning side).
  void AverageWarmStartWeights(bool last);
  void UpdateEvalAverage();  // ppo.eval_weight_ema after an update (learning side)
  absl::StatusOr<UpdateResult> UpdateNow();
  absl::StatusOr<ActResult> StartOverlapped();
  bool UpdateFinished() const;
  absl::StatusOr<UpdateResult> Finish();
  void Quiesce();  // waits for and commits an update in flight
  void UpdateThreadMain();
  torch::Tensor CpInput(const std::vector<int>& objs, bool augment, std::mt19937_64* augment_rng) const;
  std::vector<std::vector<float>> ComputeMaps(ContactPredictor& net) const;
  void RefreshMaps();  // maps from `cp`, bumps model_version
  std::pair<double, int> TrainCpOnce(const std::vector<ContactBuffer>& bufs, const std::vector<float>& success);

  // Queries (trainer_query.cc).
  absl::Status PrepareQuery(const geometry::Points& pts, const std::vector<uint8_t>& mask, float* buf,
                            std::vector<int32_t>* sel) const;
  std::vector<float> ScatterScores(const geometry::Points& pts, const std::vector<uint8_t>& mask,
                                   const std::vector<int32_t>& sel, const float* sc) const;
  std::vector<absl::StatusOr<std::vector<float>>> QueryMaps(const std::vector<MapQuery>& qs);

  // Checkpoints (trainer_checkpoint.cc).
  absl::StatusOr<Sections> Serialize() const;
  absl::StatusOr<nlohmann::json> CheckCheckpoint(const Sections& sec, const std::string& path,
                                                 std::initializer_list<const char*> sections,
                                                 std::initializer_list<const char*> more_ppo_exclusions) const;
  absl::Status Deserialize(const Sections& sec, const std::string& path);
  absl::Status DeserializePolicy(const Sections& sec, const std::string& path);
};

#define E2_TORCH_GUARD_BEGIN try {
#define E2_TORCH_GUARD_END(where_)                                     \
  }                                                                    \
  catch (const std::exception& ex) {                                   \
    return absl::InternalError(absl::StrCat(where_, ": ", ex.what())); \
  }

}  // namespace e2eaff::learner
