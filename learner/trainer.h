// learner::Trainer — the facade the server calls (torch-free header, pimpl).
//
// It owns all learning state: the contact predictor (CP) and its optimiser,
// one contact buffer per object, per-environment success EMAs, the
// actor-critic and its PPO optimiser (with the adaptive lr), the rollout
// storage, the per-object affordance maps, counters and random generators.
//
// Protocol (per control step, single-threaded caller):
//   1. The server collects, for some or all environment slots, an EnvStep:
//      the state the env is in now (`now`), and the outcome of the action it
//      was last given (task_reward, done, timeout, success, contacts, and on
//      done optionally the pre-reset `terminal` state). A slot's first step
//      (or its first after DropSlots) carries no outcome: it is ignored.
//   2. Act(batch) validates the whole batch first (nothing changes on error),
//      appends contacts (target-part frame) to the object's buffer, updates
//      the slot's success EMA on done (s <- 0.9 s + 0.1 success), adds the
//      max point reward (MPR, from the map and `terminal` if given, else
//      `now`) to the task reward, assembles the observations, runs the policy
//      in one forward pass, closes the slot's previous transition and opens a
//      new one. It returns an 11-D action per slot — except for slots that
//      have completed a horizon of transitions this iteration: those are
//      "waiting" (acted = 0) and get their action from Update().
//   3. When ReadyForUpdate() (every recording slot is waiting), either
//      - Update() (the synchronous schedule): bootstraps V(s_H), runs GAE +
//        PPO, then the CP update (when the mean success over objects exceeds
//        the gate), recomputes the maps, bumps iteration(), and returns the
//        actions for all waiting slots, computed by the new policy from their
//        stored observations; or
//      - StartUpdate() (the overlapped schedule): snapshots the rollout,
//        returns the waiting slots' actions from the current policy at once
//        and runs the same update on the trainer's update thread while the
//        caller goes on calling Act with the current policy (version k; its
//        samples record k). UpdateFinished() says when it is done (and the
//        callback of SetUpdateDoneCallback fires, from the update thread);
//        FinishUpdate() (blocking if not done) commits it: the new policy,
//        CP and maps act from then on and iteration() becomes k + 1. The
//        next update then trains on samples of versions k and k + 1 (a
//        policy lag of at most one), each against the log-probability, mean
//        and std of the policy that acted, as recorded (IMPALA / APPO's
//        bounded lag without V-trace; PPO's clip bounds the off-policy step).
//      Both compute the same update from the same snapshot; only when the
//      released actions are sampled, and by which policy, differs.
// Slots are keyed by the caller's slot id (any int32 >= 0, stable while the
// env lives). A slot that first appears while an iteration is under way is
// acted for but not recorded until the next iteration ("joining"). If a
// worker dies, DropSlots(ids) discards those slots' partial segments of this
// iteration (never mixed into a batch); they keep their object and success
// EMA, stay out of recording (never blocking an update) until they report
// again, and then rejoin like new slots. RestartAllSlots() drops every
// slot (a resumed server, whose environments all restart). A slot that
// reappears with a different object index is dropped and rejoins. A step for
// a waiting slot is an error (FailedPrecondition).
// Timeouts: with ppo.bootstrap_timeouts, a done step with timeout adds
// gamma * V(terminal) to its reward (V(s) of the pre-action state when no
// `terminal` is given). Evaluation: Act(batch, kEvaluate) uses mean actions and
// changes no state (no recording, buffers, EMAs or RNG draws).
// Scripted warm start (variant.warm_start_iterations > 0): a step whose
// has_scripted_action is set closes its transition with that action as its
// label (and marks it scripted); the update trains scripted samples by behaviour cloning
// (bc_coef * squared error of the mean, no surrogate, no KL-adaptive lr step)
// and the others by PPO, the critic on all of them. After the warm start,
// with variant.bc_aux_coef > 0, the workers keep labelling without applying
// (ScriptedActing() stays true, ScriptAppliedShare() is 0): such a step keeps
// the policy's action and its label; PPO adds bc_aux_coef * squared error.
// Variants: config.variant (no_cp: no affordance channel, MPO or MPR, no CP
// training; two_stage: stage 1 = no_cp features while buffers fill, at
// two_stage_rl_iterations the CP trains two_stage_cp_rounds rounds, then the
// policy is fine-tuned with all features on the frozen CP; SetStage forces a
// stage). Multi-task: ObjectInfo::task_index one-hot appended to the state.
// An update in flight (StartUpdate .. FinishUpdate) holds the learning side:
// Save, SetStage, TrainCpRounds and SetUpdateDoneCallback wait for it and
// commit it first (FinishUpdate then returns its statistics at once); Load
// and LoadPolicy refuse (FailedPrecondition); Update and StartUpdate refuse
// until FinishUpdate. Act, DropSlots, queries and accessors do not wait.
// Checkpoints: Save writes everything (networks, optimisers + lrs, buffers,
// success EMAs, rollout storage, maps, counters, RNG states, config, the
// catalogue hashes) atomically; Load restores it (the file's configuration
// must equal this trainer's except threads, update_threads, device, ppo.act_chunk, ppo.lag_correction,
// ppo.micro_batch and checkpoint.*, and the keys a warm start may be forked
// with, docs/TRAINING.md; the catalogue hashes must be equal); a
// resumed run continues bit for bit on the same thread count and chunking. SaveToDirectory / LoadLatest keep the
// last checkpoint.keep_last files and skip corrupted or truncated ones with a
// message.
// Units: metres; frames as in EnvState (world) and contacts (target part).
// Threading: NOT thread-safe; call every method from one thread (or under one
// mutex); the only other thread is the trainer's own update thread, which
// touches nothing the caller uses. Errors are absl::Status values; bad input
// never aborts.
// Process-wide effects: Create sets OpenBLAS to one thread unless
// OPENBLAS_NUM_THREADS or OMP_NUM_THREADS is set (LibTorch's intra-op threads
// are the learner's parallelism); and it keeps glibc's freed memory in the heap
// (mallopt mmap/trim thresholds of 1 GiB): LibTorch's per-step activations
// otherwise page-fault in afresh on every PPO step (docs/PERFORMANCE_learner.md).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "learner/config.h"
#include "learner/observation.h"

namespace e2eaff::learner {

enum class Family { kDoor, kDrawer };

struct ObjectInfo {
  std::string id;
  geometry::LabeledCloud cloud;  // canonical cloud (>= object_points points)
  // Target part pose in the object frame at q = 0 (TaskObject::PartInObject(0)):
  // the CP sees the object in its closed state in the object frame.
  Eigen::Isometry3f part_in_object_closed = Eigen::Isometry3f::Identity();
  bool has_handle = true;
  Family family = Family::kDoor;
  int task_index = 0;  // for the multi-task one-hot (variant.multi_task)
};

struct FingerClouds {
  geometry::Points finger1, finger2;  // finger_points each, in the finger frames
};

struct EnvStep {
  int32_t slot = 0;
  int32_t object = 0;  // index into the objects given at construction
  EnvState now;        // state after the last action (post-reset when done)
  // Outcome of the slot's previous action (ignored on its first step).
  float task_reward = 0.f;
  bool done = false, timeout = false, success = false;
  // |q − q after the episode's reset| at that outcome, rad or m (the
  // worker's part_displacement; CpTrainingConfig::success_signal "moved").
  float part_displacement = 0.f;
  bool has_terminal = false;
  // The episode of that outcome began from a demonstration state
  // (env.reset.demo_start_share): it does not move the object's success rate.
  bool from_demo = false;
  // The worker's scripted action for this step (the scripted warm start,
  // learner.variant.warm_start_iterations), whether or not it was applied:
  // the transition records it as its action, a behaviour-cloning label.
  bool has_scripted_action = false;
  std::array<float, 11> scripted_action{};
  // Whether the worker applied it. After the warm start (variant.bc_aux_coef)
  // an unapplied label is kept beside the policy's own action: PPO trains
  // that sample, with the auxiliary behaviour-cloning term.
  bool script_applied = true;
  EnvState terminal;  // pre-reset state when done (used for MPR and bootstrap)
  std::vector<Eigen::Vector3f> contacts_in_part;  // this step's contacts
};

struct StepBatch {
  std::vector<EnvStep> envs;
};

enum class ActMode { kTrain, kEvaluate };

struct ActResult {
  // One entry per input env, in input order.
  std::vector<int32_t> slot;
  std::vector<uint8_t> acted;  // 0: waiting for Update(), no action
  std::vector<std::array<float, 11>> actions;  // in [-1,1] when ppo.clip_actions
  std::vector<float> total_reward;  // task + MPR of the outcome (0 on a first step)
  std::vector<float> mpr;           // the MPR part
};

struct UpdateStats {
  int64_t iteration = 0;  // after the update
  int64_t samples = 0;
  double policy_loss = 0, value_loss = 0, entropy = 0, kl = 0, lr = 0, clip_fraction = 0;
  // ActorCriticConfig::value_norm: the returns' mean and std after this
  // update (value_loss is then in units of sigma^2); 0 / 1 without it.
  double value_norm_mean = 0, value_norm_std = 1;
  // Task reward (worker total + MPR; no timeout bootstraps, no reward_scale)
  // per transition recorded since the previous update.
  double mean_reward = 0;
  bool cp_trained = false;
  int cp_steps = 0;
  double cp_loss = 0;       // mean weighted loss of the CP steps
  double cp_lr = 0;
  double buffer_fill = 0;   // mean records / capacity over objects
  double mean_success = 0;  // mean over objects with slots
  std::string stage;        // "end_to_end", "no_cp", "two_stage_rl", "two_stage_finetune"
  double ppo_seconds = 0, cp_seconds = 0, map_seconds = 0;
  double update_seconds = 0;    // the whole update (PPO + CP + maps), on whichever thread ran it
  // Acting since the previous commit: observation assembly and policy forward
  // (wall), and both together as CPU time of the acting thread.
  double assemble_seconds = 0, act_seconds = 0, act_cpu_seconds = 0;
  // CPU time of the thread that ran PPO, and the CP update + maps.
  double ppo_cpu_seconds = 0, cp_cpu_seconds = 0;
  // Policy lag of the samples trained (versions between the policy that acted
  // and the one trained): 0 everywhere under Update(), <= 1 under StartUpdate().
  double policy_lag_mean = 0;
  int64_t policy_lag_max = 0;
  // max |ratio - 1| in the first minibatch before any step (PpoStats).
  double first_ratio_dev_current = -1, first_ratio_dev_lagged = -1;
  double behaviour_weight_min = 1, behaviour_weight_max = 1;  // ppo.lag_correction = decoupled
  // Samples whose action was the worker's scripted one (trained by
  // behaviour cloning, not PPO) and their squared error to the policy mean
  // (summed over action entries), averaged over the update's minibatch steps.
  int64_t scripted_samples = 0;
  double bc_loss = 0;
  int64_t labelled_samples = 0;  // PPO samples with an auxiliary BC label (variant.bc_aux_coef)
  double bc_aux_loss = 0;
  // variant.demo_replay_capacity: rows the replay holds, rows of it trained
  // this update and their squared error (before demo_replay_coef).
  int64_t demo_replay_size = 0, demo_samples = 0;
  double demo_loss = 0;
  int nonfinite_steps = 0;  // PPO minibatch steps skipped for a non-finite gradient
};

// One cloud of a batched affordance query (Trainer::QueryMaps); the pointers
// must stay valid for the call.
struct MapQuery {
  const geometry::Points* points = nullptr;
  const std::vector<uint8_t>* mask = nullptr;  // null or empty = all ones
};

struct BufferFill {
  int records = 0;
  int capacity = 0;
};

struct UpdateResult {
  UpdateStats stats;
  ActResult released;  // actions for the slots that were waiting
};

struct LoadReport {
  std::string path;                   // the file loaded
  std::vector<std::string> skipped;   // "path: reason" for each file skipped
};

enum class Stage { kEndToEnd, kNoCp, kTwoStageRl, kTwoStageFinetune };

// Keeps glibc's freed memory in the heap instead of unmapping it (mallopt
// mmap and trim thresholds of 1 GiB, once per process): LibTorch allocates a
// PPO step's activations afresh, and as fresh mappings they page-fault in
// zeroed on every step (2-10x slower, docs/PERFORMANCE_learner.md). Create
// calls it; benchmarks call it before timing.
void RetainFreedHeapMemory();

class Trainer {
 public:
  // objects: the catalogue for this run (object index = position);
  // catalogue_hashes: opaque strings stored in checkpoints and checked on Load.
  static absl::StatusOr<std::unique_ptr<Trainer>> Create(const LearnerConfig& config,
                                                         std::vector<ObjectInfo> objects, FingerClouds fingers,
                                                         std::vector<std::string> catalogue_hashes);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  absl::StatusOr<ActResult> Act(const StepBatch& batch, ActMode mode = ActMode::kTrain);
  bool ReadyForUpdate() const;  // false while an update is in flight
  absl::StatusOr<UpdateResult> Update();
  // The overlapped schedule (see the protocol above).
  absl::StatusOr<ActResult> StartUpdate();
  bool UpdateInFlight() const;
  bool UpdateFinished() const;
  absl::StatusOr<UpdateResult> FinishUpdate();  // `released` is empty: StartUpdate released them
  // Called on the update thread when an overlapped update has finished
  // running; it must not call into the trainer or wait for its caller's lock.
  // When it returns, no call of the previous callback is running or will be
  // made, so whatever that callback refers to may be destroyed.
  void SetUpdateDoneCallback(std::function<void()> callback);
  void DropSlots(const std::vector<int32_t>& slots);
  void RestartAllSlots();

  // The current map of object i (object_points scores in [0,1], x mask) and
  // the prepared points it refers to (target points in the part frame).
  absl::StatusOr<std::vector<float>> ObjectMap(int object) const;
  absl::StatusOr<PreparedObject> ObjectPoints(int object) const;
  // Affordance query for any cloud (object frame, metres): resampled to
  // object_points by FPS (or repeated when smaller), scored by the CP in eval
  // mode, mapped back to every input point (nearest sampled point). Scores
  // are multiplied by the mask when one is given (mask empty = all ones).
  absl::StatusOr<std::vector<float>> QueryMap(const geometry::Points& points, const std::vector<uint8_t>& mask);
  // The same for several clouds in one CP forward pass ([B, object_points, 4]);
  // one result per query, in order: an invalid query gets its own error and
  // does not fail the others. Each result equals QueryMap of that query
  // (eval mode: no batch statistics; up to float rounding of the batched
  // kernels).
  std::vector<absl::StatusOr<std::vector<float>>> QueryMaps(const std::vector<MapQuery>& queries);

  // Two-stage control and offline CP training (rounds x cp epochs).
  void SetStage(Stage stage);
  Stage stage() const;
  absl::StatusOr<double> TrainCpRounds(int rounds, bool ignore_gate);

  std::vector<float> ObjectSuccessRates() const;  // per object (0 without slots)
  std::vector<BufferFill> ObjectBufferFill() const;  // per object contact-buffer records
  int64_t iteration() const;
  int64_t policy_version() const;  // == iteration()
  // True while iteration() < variant.warm_start_iterations (and after it
  // with variant.bc_aux_coef > 0): the server sends Actions.scripted, the
  // workers run their scripts and report their actions; they apply them on
  // a share ScriptAppliedShare() of the steps, replacing Act's.
  bool ScriptedActing() const;
  // The share of scripted steps that apply the script (Actions.
  // script_applied_share): 1, or with variant.warm_start_dagger
  // 1 - iteration() / warm_start_iterations; 0 after the warm start.
  float ScriptAppliedShare() const;
  int64_t env_steps() const;       // recorded transitions so far
  int64_t model_version() const;   // CP version (bumped per CP update)
  const LearnerConfig& config() const;
  int num_objects() const;
  int action_dim() const;
  int PolicyStateDim() const;

  absl::Status Save(const std::string& path);
  absl::Status Load(const std::string& path);
  // Loads only the networks, stage and counters of a checkpoint (for
  // evaluating a policy on other objects, e.g. the test split): the
  // configuration must match (ppo.num_envs may differ), objects and catalogue
  // hashes may not; the maps are recomputed for this trainer's objects.
  absl::Status LoadPolicy(const std::string& path);
  // Writes dir/ckpt-<iteration>.e2ck and prunes to checkpoint.keep_last.
  absl::StatusOr<std::string> SaveToDirectory(const std::string& dir);
  // Loads the newest valid checkpoint of dir. NotFound when none is valid and
  // none is an intact file of another configuration or catalogue (then
  // FailedPrecondition: a fresh start would overwrite that run).
  absl::StatusOr<LoadReport> LoadLatest(const std::string& dir);

  // FLOPs of one policy forward per sample and one CP forward per cloud
  // (matmuls only, 2*m*n*k), for benchmarks.
  double PolicyForwardFlops() const;
  double CpForwardFlops() const;

 private:
  struct Impl;
  explicit Trainer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace e2eaff::learner
