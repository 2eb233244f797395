// Configuration of the learner: every number of method.md §4–§8 and §12 as a
// field whose default is the method's value.
//
// Contract: LearnerConfig::FromJson parses a JSON object whose keys are a
// subset of the fields below (missing keys keep their defaults); unknown keys
// and out-of-range values are rejected with a message naming the JSON path
// (e.g. "ppo.clip: must be in (0, 1], got 2"). ToJson writes every field, so
// FromJson(ToJson(c)) == c. Torch-free header; no threading concerns (plain
// values). Units: metres, seconds.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace e2eaff::learner {

// One set-abstraction level of PointNet++ SSG (method.md §7 table).
struct SaLevelConfig {
  int npoint = 0;
  float radius = 0.f;  // in the normalised grouping coordinates
  int k = 32;
  std::vector<int> mlp;  // output widths of the shared MLP layers
};

struct ContactPredictorConfig {
  // Default: method.md §7 (SA 1024/256/64/16, FP 4 levels, head 128).
  std::vector<SaLevelConfig> sa = {{1024, 0.1f, 32, {32, 32, 64}},
                                   {256, 0.2f, 32, {64, 64, 128}},
                                   {64, 0.4f, 32, {128, 128, 256}},
                                   {16, 0.8f, 32, {256, 256, 512}}};
  // fp[0] propagates SA4 -> SA3, ..., fp[last] SA1 -> input points.
  std::vector<std::vector<int>> fp = {{256, 256}, {256, 256}, {256, 128}, {128, 128, 128}};
  int head_width = 128;          // 128 -> 128 (BN, ReLU), Linear 128->128, lrelu, ->1
  float leaky_relu_slope = 0.01f;
  bool normalize_xyz = true;     // centre + unit-sphere scale per cloud for grouping
  double bn_momentum = 0.1;
  double bn_eps = 1e-5;
};

struct ActorCriticConfig {
  std::vector<int> point_mlp = {256, 256};  // 9 -> 256 -> 256, ReLU, no norm
  int pool_max_channels = 128;              // max over the first C, mean over the rest
  std::vector<int> global_mlp = {256, 128};  // 256 -> 256 -> 128, ReLU
  std::vector<int> head_mlp = {512, 512, 64};  // [feat, state] -> ... (ELU)
  int action_dim = 11;
  float init_log_std = 0.f;  // std = exp(log_std) = 1
  // Beyond the method (which shares the backbone, method.md §7): false feeds
  // the critic head the backbone's features through a stop-gradient, so the
  // value loss trains only the critic head and the backbone learns from the
  // actor's losses alone.
  bool critic_backbone_grad = true;
  // Beyond the method: the critic learns normalised returns (PopArt, van
  // Hasselt et al. 2016, "Learning values across many orders of
  // magnitude"). Running moments of the returns (an EMA with debiasing,
  // value_norm_decay per update) give mean mu and std sigma; the critic's
  // loss compares its raw output with (return - mu) / sigma, the value
  // used for GAE and bootstraps is raw * sigma + mu, and each change of
  // (mu, sigma) rescales the critic's output layer so that this value is
  // unchanged. The value loss thus stays O(1) when the returns jump by an
  // order of magnitude (an opening task's first successes), instead of
  // swamping the shared backbone and the gradient-norm clip.
  bool value_norm = false;
  float value_norm_decay = 0.99f;  // per update, in (0, 1)
};

struct ObservationConfig {
  int object_points = 2048;     // deterministic FPS from the canonical cloud
  int finger_points = 32;       // per finger (two fingers)
  int state_dim = 49;           // 0..42 from the simulator, 43..48 MPO
  int sim_state_dims = 43;
  float clip = 5.f;             // observations clipped to +-clip
  float mp_window = 0.1f;       // MP = mean of points with aff >= max - window
  // State dims 33..41 hold the previous action (method.md §4). false zeroes
  // them in the policy's input (beyond the method): a policy cloned from a
  // script otherwise learns to repeat its previous action (the "copycat"
  // shortcut of behaviour cloning from histories) and drifts on its own.
  bool previous_actions = true;
  // > 0 (beyond the method): one more state dim after dims 0..48 and the
  // task one-hot, the episode's step counter / this value, clipped to
  // [0, 1] (1 at the step that ends the episode). It must equal the task's
  // sim.task.episode_length (the server checks). The phased scripts a
  // policy is cloned from switch phases at times the observation does not
  // otherwise show; time left is also what a finite-horizon value depends on.
  int episode_progress_steps = 0;
};

struct PpoConfig {
  int num_envs = 352;           // the server spawns this many (storage hint only)
  int horizon = 16;
  int minibatches = 8;
  int epochs = 2;
  float clip = 0.2f;
  double lr = 3e-4;
  bool adaptive_kl = true;
  double kl_high = 0.016;       // KL > kl_high -> lr / lr_factor
  double kl_low = 0.004;        // KL < kl_low  -> lr * lr_factor
  double lr_factor = 1.5;
  double lr_min = 2e-8;
  double lr_max = 2e-4;
  float gamma = 0.99f;
  float lambda = 0.95f;
  float entropy_coef = 0.f;
  float value_coef = 2.f;       // unclipped value loss
  float max_grad_norm = 1.f;
  bool normalize_advantages = true;
  bool bootstrap_timeouts = true;  // method.md §12: V(s_T) at timeouts
  bool clip_actions = true;        // returned actions clipped to [-1, 1]
  // Beyond the method: the rewards PPO sees (GAE, the critic's targets) are
  // multiplied by this; the advantages are normalised anyway, so it changes
  // only the critic's units, i.e. the value loss's weight against the
  // surrogate's in the shared backbone and in the clipped gradient norm.
  // Reported rewards stay unscaled.
  float reward_scale = 1.f;
  // Implementation knobs (not method numbers): cache-sized chunks measured
  // fastest here (docs/PERFORMANCE_learner.md); results equal up to float
  // summation order.
  int act_chunk = 4;               // envs per forward chunk when acting (0 = all)
  // Samples acted by an older policy than the one trained (the overlapped
  // schedule's lag): "decoupled" clips the ratio around the policy at the
  // update's start (the proximal policy) and weights each sample by
  // proximal / behaviour probability (Hilton et al. 2022, "Batch
  // size-invariance for policy optimization"); "behaviour" clips around the
  // policy that acted (APPO). Equal for samples of lag 0, so the sync
  // schedule is unaffected.
  std::string lag_correction = "decoupled";
  int micro_batch = 8;             // samples per fwd/bwd chunk in an update (0 = whole minibatch)
  // Threads that share each minibatch's micro-batches, each on its own
  // replica of the policy (data parallelism for the update). Gradients are
  // summed in micro-batch order, so the result is bitwise that of 1 thread.
  int micro_batch_threads = 1;
  // Beyond the method: beta in [0, 1) of an exponential moving average of
  // the actor-critic's parameters, updated after every update (batch-norm
  // statistics copied from the current network, as for the warm start's
  // average). 0 = off. It never acts or trains: the checkpoint keeps it
  // beside the policy ("ac_eval_ema"), and `export-policy --weights
  // average` exports it, for evaluation of a policy smoothed over roughly
  // 1 / (1 - beta) updates. Affects no training number, so a run may be
  // resumed with another value: a stored average continues under the new
  // beta; without one (or with 0) it starts at the next update's policy.
  double eval_weight_ema = 0.0;
};

struct ContactBufferConfig {
  int capacity = 512;
  std::string eviction = "random";  // "random" | "lowest_reward" | "highest_reward"
  float gt_radius = 0.1f;           // Eq. 1 r, metres
  float gt_eps = 1e-6f;
  std::string gt_normalization = "per_object";  // "per_object" | "global"
};

struct CpTrainingConfig {
  float success_gate = 0.1f;     // train only when mean success > gate
  int epochs = 6;                // 6 doors, 2 drawers
  int minibatch_objects = 22;
  float scale_min = 0.85f, scale_max = 1.15f;
  double lr = 5e-5;              // 5e-5 close_door, 1e-4 open_door, 1e-3 drawers
  float loss_weight = 1.f;       // 1 doors, 100 drawers
  double weight_decay = 1e-5;
  float success_ema = 0.9f;      // s <- ema s + (1 - ema) success
  // Which outcome of a training episode the success rates count (beyond the
  // method: method.md §2, the training EMA counts the final step): "final_step" (the method)
  // or "any_step" (success at some step of the episode; a task whose
  // policies reach the goal but do not yet hold it there then opens the gate
  // and weights Eq. 2 by that). The same rates feed the gate, Eq. 2's
  // weights and the reported training success EMA.
  // "moved": the part moved by more than moved_threshold at some step
  // (|q − q at reset|, as the diagnostics' episode_moved; or the criterion
  // held). A progress signal for a task with no success yet: the gate opens
  // on the objects the policy moves, Eq. 2 weights them by how often, and
  // the CP learns from the start where contacts move the part (with
  // sim.contacts.only_while_moving the buffers hold only such contacts).
  std::string success_signal = "final_step";
  float moved_threshold = 0.01f;  // rad or m, for success_signal "moved"
};

struct RewardConfig {
  float mpr_coef = 0.1f;          // c: 0.1 close_door, 0.01 others
  float mpr_threshold = 0.1f;     // dist doubled when d <= thr
};

// Baselines and ablations (method.md §10).
struct VariantConfig {
  std::string mode = "end_to_end";  // "end_to_end" | "no_cp" | "two_stage"
  bool use_mpo = true;
  bool use_mpr = true;
  bool affordance_channel = true;
  bool multi_task = false;          // append a one-hot task id to the state
  int num_tasks = 4;                // one-hot width when multi_task
  int two_stage_rl_iterations = 1000;  // stage 1 length (iterations)
  int two_stage_cp_rounds = 50;        // CP updates between stage 1 and stage 3
  // Scripted warm start (beyond the method; docs/TRAINING.md): for the first
  // warm_start_iterations iterations the workers act with their scripted
  // controllers (Actions.scripted) and the actor is trained by behaviour
  // cloning on those samples — loss bc_coef * |mean(s) - a_scripted|^2 —
  // instead of the PPO surrogate (the critic's value loss as usual), with
  // warm_start_epochs passes (0 = ppo.epochs); PPO takes over afterwards.
  // Their episodes count in the success rates and fill the contact buffers
  // like any other (the CP gate may open on them).
  // warm_start_dagger: the share of steps on which the script's action is
  // applied falls linearly from 1 (iteration 0) to 1/N (the last), the others
  // apply the policy's and are labelled by the script (DAgger); false: 1.
  // handoff_lr > 0: PPO's first update after the warm start starts from a
  // fresh Adam state at this lr (the KL rule adapts it from there); 0 keeps
  // the warm start's optimiser and lr. Adam's second moments from behaviour
  // cloning are far smaller than the surrogate's gradients (which scale as
  // 1/std), so the first PPO steps on the old state are many times lr.
  int warm_start_iterations = 0;
  int warm_start_epochs = 0;
  float bc_coef = 1.f;
  bool warm_start_dagger = false;
  double handoff_lr = 0.0;
  // handoff_critic_iterations = K > 0: the K iterations after the warm start
  // train only the critic head (its parameters, those named "critic*": the
  // actor, its log-std and the shared backbone stay as cloned) on a fresh
  // Adam state at ppo.lr, so that the values PPO's advantages come from
  // describe the stochastic policy's returns, not the script's; PPO proper
  // (and handoff_lr's fresh optimiser) starts at iteration N + K.
  int handoff_critic_iterations = 0;
  // > 0: after the warm start, PPO splits each batch into this many
  // minibatches / passes instead of ppo.minibatches / ppo.epochs (which the
  // cloning keeps). 1 and 1 = one Adam step per iteration; with one
  // minibatch the KL rule sees KL 0 (measured before the step) and the lr
  // stays where the handoff put it.
  int handoff_minibatches = 0;
  int handoff_epochs = 0;
  // warm_start_final_lr > 0: the behaviour cloning's lr falls geometrically
  // from ppo.lr at iteration 0 to this at the warm start's last iteration
  // (0: ppo.lr throughout); PPO then continues from it (or handoff_lr).
  double warm_start_final_lr = 0.0;
  // warm_start_weight_ema = tau in (0, 1): the actor-critic's parameters are
  // averaged over the warm start (after each of its updates the average
  // moves by 1 - tau toward them; it starts at the first update's result)
  // and the networks take the average at the warm start's last update, so
  // PPO and an evaluation start from it rather than from the last update's
  // parameters, which swing from one iteration to the next (Polyak
  // averaging). 0: off.
  double warm_start_weight_ema = 0.0;
  // bc_aux_coef > 0 (with a warm start): after it the workers keep running
  // their script on the policy's states without applying it (labels only),
  // and PPO's loss adds bc_aux_coef * |mean(s) - a_scripted|^2 on those
  // samples, so that reinforcement learning improves on the cloned skill
  // instead of unlearning it (DAPG-style; a constant weight).
  float bc_aux_coef = 0.f;
  // demo_replay_capacity > 0 (with a warm start): a uniform sample of up to
  // that many of the warm start's scripted samples is kept (DemoReplay), and
  // every PPO minibatch step after it adds demo_replay_coef x the squared
  // error of the policy mean to the script's action on demo_replay_batch
  // rows drawn from it: the script's own trajectories, with their
  // consistent labels, keep being cloned while PPO improves on them.
  int demo_replay_capacity = 0;
  float demo_replay_coef = 1.f;
  int demo_replay_batch = 32;
  // warm_start_replay_batch > 0 (with demo_replay_capacity): every
  // behaviour-cloning minibatch step of the warm start also trains
  // demo_replay_coef x the same squared error on that many rows drawn from
  // the replay, i.e. on the whole demonstration set so far rather than
  // only on the iteration's own batch, whose 16 steps of 32 episodes the
  // warm start's epochs otherwise fit and then forget. 0: off.
  int warm_start_replay_batch = 0;
};

struct CheckpointConfig {
  int keep_last = 5;
  int every_iterations = 200;
};

struct LearnerConfig {
  std::string task = "close_door";
  uint64_t seed = 1;
  int threads = 2;            // torch::set_num_threads at Trainer construction
  // Intra-op threads of the overlapped schedule's update thread (0 = threads):
  // the update may use a core the collection leaves idle.
  int update_threads = 0;
  std::string device = "cpu";  // "cpu" | "cuda" | "cuda:N"
  ObservationConfig observation;
  ContactPredictorConfig contact_predictor;
  ActorCriticConfig actor_critic;
  PpoConfig ppo;
  ContactBufferConfig contact_buffer;
  CpTrainingConfig cp_training;
  RewardConfig reward;
  VariantConfig variant;
  CheckpointConfig checkpoint;

  static absl::StatusOr<LearnerConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
  // Consistency checks across sections (also run by FromJson).
  absl::Status Validate() const;

  // Derived switches.
  bool CpEnabled() const { return variant.mode != "no_cp"; }
  // Policy input dimension of the state vector (49 [+ one-hot] [+ progress]).
  int PolicyStateDim() const { return ProgressDim() + (observation.episode_progress_steps > 0 ? 1 : 0); }
  // Index of the episode-progress dim (ObservationConfig::episode_progress_steps).
  int ProgressDim() const { return observation.state_dim + (variant.multi_task ? variant.num_tasks : 0); }
};

// Applies the per-task defaults of method.md §5/§6 (cp epochs, lr, loss
// weight, MPR coefficient) for task in {close_door, open_door, push_drawer,
// pull_drawer}. FromJson applies them first when "task" is given, then the
// explicit fields on top.
absl::Status ApplyTaskDefaults(const std::string& task, LearnerConfig* config);

}  // namespace e2eaff::learner
