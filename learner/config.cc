#include "learner/config.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace e2eaff::learner {
namespace {

using nlohmann::json;

// Reads fields of one JSON object, remembering which keys were consumed so
// that unknown keys can be rejected. Errors name the full path.
class ObjReader {
 public:
  ObjReader(const json& j, std::string path) : j_(j), path_(std::move(path)) {}

  absl::Status CheckObject() const {
    if (!j_.is_object()) return absl::InvalidArgumentError(absl::StrCat(Where(""), "must be a JSON object"));
    return absl::OkStatus();
  }
  std::string Where(const std::string& key) const {
    std::string p = path_.empty() ? key : (key.empty() ? path_ : path_ + "." + key);
    return p.empty() ? std::string("config: ") : p + ": ";
  }
  bool Has(const std::string& key) {
    used_.insert(key);
    return j_.contains(key);
  }
  const json& At(const std::string& key) const { return j_.at(key); }

  template <typename T>
  absl::Status Num(const std::string& key, T* out, double lo, double hi, bool lo_open = false) {
    if (!Has(key)) return absl::OkStatus();
    const json& v = j_.at(key);
    if (!v.is_number()) return absl::InvalidArgumentError(absl::StrCat(Where(key), "must be a number"));
    double d = v.get<double>();
    if (std::is_integral<T>::value && !v.is_number_integer() && !v.is_number_unsigned())
      return absl::InvalidArgumentError(absl::StrCat(Where(key), "must be an integer, got ", v.dump()));
    if (!std::isfinite(d) || d < lo || d > hi || (lo_open && d <= lo))
      return absl::InvalidArgumentError(absl::StrCat(Where(key), "must be in ", lo_open ? "(" : "[", lo, ", ", hi,
                                                     "], got ", v.dump()));
    *out = std::is_integral<T>::value ? static_cast<T>(v.get<int64_t>()) : static_cast<T>(d);
    return absl::OkStatus();
  }
  absl::Status Bool(const std::string& key, bool* out) {
    if (!Has(key)) return absl::OkStatus();
    if (!j_.at(key).is_boolean()) return absl::InvalidArgumentError(absl::StrCat(Where(key), "must be a boolean"));
    *out = j_.at(key).get<bool>();
    return absl::OkStatus();
  }
  absl::Status Str(const std::string& key, std::string* out, const std::vector<std::string>& allowed = {}) {
    if (!Has(key)) return absl::OkStatus();
    if (!j_.at(key).is_string()) return absl::InvalidArgumentError(absl::StrCat(Where(key), "must be a string"));
    std::string s = j_.at(key).get<std::string>();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), s) == allowed.end())
      return absl::InvalidArgumentError(
          absl::StrCat(Where(key), "must be one of {", absl::StrJoin(allowed, ", "), "}, got \"", s, "\""));
    *out = s;
    return absl::OkStatus();
  }
  absl::Status IntList(const std::string& key, std::vector<int>* out, int lo, int hi) {
    if (!Has(key)) return absl::OkStatus();
    return ParseIntList(j_.at(key), Where(key), out, lo, hi);
  }
  // `where` is "path: " as produced by Where(); element errors read "path[i]: ...".
  static absl::Status ParseIntList(const json& v, const std::string& where, std::vector<int>* out, int lo, int hi) {
    const std::string base = where.size() >= 2 ? where.substr(0, where.size() - 2) : where;
    if (!v.is_array() || v.empty()) return absl::InvalidArgumentError(absl::StrCat(where, "must be a non-empty array"));
    std::vector<int> r;
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number_integer())
        return absl::InvalidArgumentError(absl::StrCat(base, "[", i, "]: must be an integer"));
      int64_t x = v[i].get<int64_t>();
      if (x < lo || x > hi)
        return absl::InvalidArgumentError(absl::StrCat(base, "[", i, "]: must be in [", lo, ", ", hi, "], got ", x));
      r.push_back(static_cast<int>(x));
    }
    *out = r;
    return absl::OkStatus();
  }
  absl::Status Finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key()))
        return absl::InvalidArgumentError(absl::StrCat(Where(it.key()), "unknown key"));
    return absl::OkStatus();
  }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> used_;
};

#define E2_RETURN_IF_ERROR(expr)            \
  do {                                      \
    absl::Status _st = (expr);              \
    if (!_st.ok()) return _st;              \
  } while (0)

constexpr double kBig = 1e12;

absl::Status ParseCp(const json& j, ContactPredictorConfig* c) {
  ObjReader r(j, "contact_predictor");
  E2_RETURN_IF_ERROR(r.CheckObject());
  if (r.Has("sa")) {
    const json& a = r.At("sa");
    if (!a.is_array() || a.empty()) return absl::InvalidArgumentError("contact_predictor.sa: must be a non-empty array");
    std::vector<SaLevelConfig> levels;
    for (size_t i = 0; i < a.size(); ++i) {
      ObjReader lr(a[i], absl::StrCat("contact_predictor.sa[", i, "]"));
      E2_RETURN_IF_ERROR(lr.CheckObject());
      SaLevelConfig l;
      E2_RETURN_IF_ERROR(lr.Num("npoint", &l.npoint, 1, 1 << 20));
      E2_RETURN_IF_ERROR(lr.Num("radius", &l.radius, 0, 100, true));
      E2_RETURN_IF_ERROR(lr.Num("k", &l.k, 1, 1024));
      E2_RETURN_IF_ERROR(lr.IntList("mlp", &l.mlp, 1, 1 << 14));
      E2_RETURN_IF_ERROR(lr.Finish());
      if (l.npoint == 0 || l.mlp.empty())
        return absl::InvalidArgumentError(absl::StrCat("contact_predictor.sa[", i, "]: npoint and mlp are required"));
      levels.push_back(l);
    }
    c->sa = levels;
  }
  if (r.Has("fp")) {
    const json& a = r.At("fp");
    if (!a.is_array()) return absl::InvalidArgumentError("contact_predictor.fp: must be an array");
    std::vector<std::vector<int>> fp;
    for (size_t i = 0; i < a.size(); ++i) {
      std::vector<int> l;
      E2_RETURN_IF_ERROR(ObjReader::ParseIntList(a[i], absl::StrCat("contact_predictor.fp[", i, "]: "), &l, 1, 1 << 14));
      fp.push_back(l);
    }
    c->fp = fp;
  }
  E2_RETURN_IF_ERROR(r.Num("head_width", &c->head_width, 1, 1 << 14));
  E2_RETURN_IF_ERROR(r.Num("leaky_relu_slope", &c->leaky_relu_slope, 0, 1));
  E2_RETURN_IF_ERROR(r.Bool("normalize_xyz", &c->normalize_xyz));
  E2_RETURN_IF_ERROR(r.Num("bn_momentum", &c->bn_momentum, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("bn_eps", &c->bn_eps, 0, 1, true));
  return r.Finish();
}

absl::Status ParseAc(const json& j, ActorCriticConfig* c) {
  ObjReader r(j, "actor_critic");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.IntList("point_mlp", &c->point_mlp, 1, 1 << 14));
  E2_RETURN_IF_ERROR(r.Num("pool_max_channels", &c->pool_max_channels, 0, 1 << 14));
  E2_RETURN_IF_ERROR(r.IntList("global_mlp", &c->global_mlp, 1, 1 << 14));
  E2_RETURN_IF_ERROR(r.IntList("head_mlp", &c->head_mlp, 1, 1 << 14));
  E2_RETURN_IF_ERROR(r.Num("action_dim", &c->action_dim, 1, 1024));
  E2_RETURN_IF_ERROR(r.Num("init_log_std", &c->init_log_std, -20, 5));
  E2_RETURN_IF_ERROR(r.Bool("critic_backbone_grad", &c->critic_backbone_grad));
  E2_RETURN_IF_ERROR(r.Bool("value_norm", &c->value_norm));
  E2_RETURN_IF_ERROR(r.Num("value_norm_decay", &c->value_norm_decay, 0, 0.9999, true));
  return r.Finish();
}

absl::Status ParseObs(const json& j, ObservationConfig* c) {
  ObjReader r(j, "observation");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("object_points", &c->object_points, 1, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("finger_points", &c->finger_points, 0, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("state_dim", &c->state_dim, 49, 49));
  E2_RETURN_IF_ERROR(r.Num("sim_state_dims", &c->sim_state_dims, 43, 43));
  E2_RETURN_IF_ERROR(r.Num("clip", &c->clip, 0, kBig, true));
  E2_RETURN_IF_ERROR(r.Num("mp_window", &c->mp_window, 0, 1));
  E2_RETURN_IF_ERROR(r.Bool("previous_actions", &c->previous_actions));
  E2_RETURN_IF_ERROR(r.Num("episode_progress_steps", &c->episode_progress_steps, 0, 1000000));
  return r.Finish();
}

absl::Status ParsePpo(const json& j, PpoConfig* c) {
  ObjReader r(j, "ppo");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("num_envs", &c->num_envs, 1, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("horizon", &c->horizon, 1, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("minibatches", &c->minibatches, 1, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("epochs", &c->epochs, 1, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("clip", &c->clip, 0, 1, true));
  E2_RETURN_IF_ERROR(r.Num("lr", &c->lr, 0, 1, true));
  E2_RETURN_IF_ERROR(r.Bool("adaptive_kl", &c->adaptive_kl));
  E2_RETURN_IF_ERROR(r.Num("kl_high", &c->kl_high, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("kl_low", &c->kl_low, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("lr_factor", &c->lr_factor, 1, 100));
  E2_RETURN_IF_ERROR(r.Num("lr_min", &c->lr_min, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("lr_max", &c->lr_max, 0, 1, true));
  E2_RETURN_IF_ERROR(r.Num("gamma", &c->gamma, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("lambda", &c->lambda, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("entropy_coef", &c->entropy_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("value_coef", &c->value_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("max_grad_norm", &c->max_grad_norm, 0, kBig, true));
  E2_RETURN_IF_ERROR(r.Bool("normalize_advantages", &c->normalize_advantages));
  E2_RETURN_IF_ERROR(r.Bool("bootstrap_timeouts", &c->bootstrap_timeouts));
  E2_RETURN_IF_ERROR(r.Bool("clip_actions", &c->clip_actions));
  E2_RETURN_IF_ERROR(r.Num("reward_scale", &c->reward_scale, 0, 1e3, true));
  E2_RETURN_IF_ERROR(r.Num("act_chunk", &c->act_chunk, 0, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("micro_batch", &c->micro_batch, 0, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("micro_batch_threads", &c->micro_batch_threads, 1, 64));
  E2_RETURN_IF_ERROR(r.Str("lag_correction", &c->lag_correction, {"decoupled", "behaviour"}));
  E2_RETURN_IF_ERROR(r.Num("eval_weight_ema", &c->eval_weight_ema, 0, 0.999999999));
  return r.Finish();
}

absl::Status ParseCb(const json& j, ContactBufferConfig* c) {
  ObjReader r(j, "contact_buffer");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("capacity", &c->capacity, 1, 1 << 20));
  E2_RETURN_IF_ERROR(r.Str("eviction", &c->eviction, {"random", "lowest_reward", "highest_reward"}));
  E2_RETURN_IF_ERROR(r.Num("gt_radius", &c->gt_radius, 0, 100, true));
  E2_RETURN_IF_ERROR(r.Num("gt_eps", &c->gt_eps, 0, 1));
  E2_RETURN_IF_ERROR(r.Str("gt_normalization", &c->gt_normalization, {"per_object", "global"}));
  return r.Finish();
}

absl::Status ParseCpt(const json& j, CpTrainingConfig* c) {
  ObjReader r(j, "cp_training");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("success_gate", &c->success_gate, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("epochs", &c->epochs, 0, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("minibatch_objects", &c->minibatch_objects, 1, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("scale_min", &c->scale_min, 0, 100, true));
  E2_RETURN_IF_ERROR(r.Num("scale_max", &c->scale_max, 0, 100, true));
  E2_RETURN_IF_ERROR(r.Num("lr", &c->lr, 0, 1, true));
  E2_RETURN_IF_ERROR(r.Num("loss_weight", &c->loss_weight, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("weight_decay", &c->weight_decay, 0, 1));
  E2_RETURN_IF_ERROR(r.Num("success_ema", &c->success_ema, 0, 1));
  E2_RETURN_IF_ERROR(r.Str("success_signal", &c->success_signal, {"final_step", "any_step", "moved"}));
  E2_RETURN_IF_ERROR(r.Num("moved_threshold", &c->moved_threshold, 0, 100, true));
  return r.Finish();
}

absl::Status ParseReward(const json& j, RewardConfig* c) {
  ObjReader r(j, "reward");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("mpr_coef", &c->mpr_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("mpr_threshold", &c->mpr_threshold, 0, 100));
  return r.Finish();
}

absl::Status ParseVariant(const json& j, VariantConfig* c) {
  ObjReader r(j, "variant");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Str("mode", &c->mode, {"end_to_end", "no_cp", "two_stage"}));
  E2_RETURN_IF_ERROR(r.Bool("use_mpo", &c->use_mpo));
  E2_RETURN_IF_ERROR(r.Bool("use_mpr", &c->use_mpr));
  E2_RETURN_IF_ERROR(r.Bool("affordance_channel", &c->affordance_channel));
  E2_RETURN_IF_ERROR(r.Bool("multi_task", &c->multi_task));
  E2_RETURN_IF_ERROR(r.Num("num_tasks", &c->num_tasks, 1, 1024));
  E2_RETURN_IF_ERROR(r.Num("two_stage_rl_iterations", &c->two_stage_rl_iterations, 0, 1 << 30));
  E2_RETURN_IF_ERROR(r.Num("two_stage_cp_rounds", &c->two_stage_cp_rounds, 0, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("warm_start_iterations", &c->warm_start_iterations, 0, 1 << 30));
  E2_RETURN_IF_ERROR(r.Num("warm_start_epochs", &c->warm_start_epochs, 0, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("bc_coef", &c->bc_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Bool("warm_start_dagger", &c->warm_start_dagger));
  E2_RETURN_IF_ERROR(r.Num("handoff_lr", &c->handoff_lr, 0, 1.0));
  E2_RETURN_IF_ERROR(r.Num("handoff_critic_iterations", &c->handoff_critic_iterations, 0, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("handoff_minibatches", &c->handoff_minibatches, 0, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("handoff_epochs", &c->handoff_epochs, 0, 1 << 16));
  E2_RETURN_IF_ERROR(r.Num("bc_aux_coef", &c->bc_aux_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("warm_start_final_lr", &c->warm_start_final_lr, 0, 1.0));
  E2_RETURN_IF_ERROR(r.Num("warm_start_weight_ema", &c->warm_start_weight_ema, 0, 0.999999999));
  if (c->warm_start_weight_ema > 0 && c->warm_start_iterations == 0) {
    return absl::InvalidArgumentError(
        "variant.warm_start_weight_ema: needs warm_start_iterations > 0 (it averages the warm start's updates)");
  }
  E2_RETURN_IF_ERROR(r.Num("demo_replay_capacity", &c->demo_replay_capacity, 0, 1 << 24));
  E2_RETURN_IF_ERROR(r.Num("demo_replay_coef", &c->demo_replay_coef, 0, kBig));
  E2_RETURN_IF_ERROR(r.Num("demo_replay_batch", &c->demo_replay_batch, 1, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("warm_start_replay_batch", &c->warm_start_replay_batch, 0, 1 << 20));
  if (c->warm_start_replay_batch > 0 && c->demo_replay_capacity == 0) {
    return absl::InvalidArgumentError(
        "variant.warm_start_replay_batch: needs demo_replay_capacity > 0 (its rows come from the replay)");
  }
  if (c->demo_replay_capacity > 0 && c->warm_start_iterations == 0) {
    return absl::InvalidArgumentError(
        "variant.demo_replay_capacity: needs warm_start_iterations > 0 (the replay holds the warm start's samples)");
  }
  if (c->bc_aux_coef > 0 && c->warm_start_iterations == 0) {
    return absl::InvalidArgumentError(
        "variant.bc_aux_coef: needs warm_start_iterations > 0 (its labels come from the warm start's scripts)");
  }
  return r.Finish();
}

absl::Status ParseCk(const json& j, CheckpointConfig* c) {
  ObjReader r(j, "checkpoint");
  E2_RETURN_IF_ERROR(r.CheckObject());
  E2_RETURN_IF_ERROR(r.Num("keep_last", &c->keep_last, 1, 1 << 20));
  E2_RETURN_IF_ERROR(r.Num("every_iterations", &c->every_iterations, 1, 1 << 30));
  return r.Finish();
}

}  // namespace

absl::Status ApplyTaskDefaults(const std::string& task, LearnerConfig* c) {
  if (task == "close_door") {
    c->cp_training.epochs = 6; c->cp_training.lr = 5e-5; c->cp_training.loss_weight = 1.f; c->reward.mpr_coef = 0.1f;
  } else if (task == "open_door") {
    c->cp_training.epochs = 6; c->cp_training.lr = 1e-4; c->cp_training.loss_weight = 1.f; c->reward.mpr_coef = 0.01f;
  } else if (task == "push_drawer" || task == "pull_drawer") {
    c->cp_training.epochs = 2; c->cp_training.lr = 1e-3; c->cp_training.loss_weight = 100.f; c->reward.mpr_coef = 0.01f;
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "task: must be one of {close_door, open_door, push_drawer, pull_drawer}, got \"", task, "\""));
  }
  c->task = task;
  return absl::OkStatus();
}

absl::StatusOr<LearnerConfig> LearnerConfig::FromJson(const json& j) {
  LearnerConfig c;
  ObjReader r(j, "");
  E2_RETURN_IF_ERROR(r.CheckObject());
  std::string task = c.task;
  E2_RETURN_IF_ERROR(r.Str("task", &task));
  E2_RETURN_IF_ERROR(ApplyTaskDefaults(task, &c));
  E2_RETURN_IF_ERROR(r.Num("seed", &c.seed, 0, 9.0e18));
  E2_RETURN_IF_ERROR(r.Num("threads", &c.threads, 1, 1024));
  E2_RETURN_IF_ERROR(r.Num("update_threads", &c.update_threads, 0, 1024));
  E2_RETURN_IF_ERROR(r.Str("device", &c.device));
  if (!(c.device == "cpu" || c.device == "cuda" || c.device.rfind("cuda:", 0) == 0))
    return absl::InvalidArgumentError(absl::StrCat("device: must be cpu, cuda or cuda:N, got \"", c.device, "\""));
  if (r.Has("observation")) E2_RETURN_IF_ERROR(ParseObs(r.At("observation"), &c.observation));
  if (r.Has("contact_predictor")) E2_RETURN_IF_ERROR(ParseCp(r.At("contact_predictor"), &c.contact_predictor));
  if (r.Has("actor_critic")) E2_RETURN_IF_ERROR(ParseAc(r.At("actor_critic"), &c.actor_critic));
  if (r.Has("ppo")) E2_RETURN_IF_ERROR(ParsePpo(r.At("ppo"), &c.ppo));
  if (r.Has("contact_buffer")) E2_RETURN_IF_ERROR(ParseCb(r.At("contact_buffer"), &c.contact_buffer));
  if (r.Has("cp_training")) E2_RETURN_IF_ERROR(ParseCpt(r.At("cp_training"), &c.cp_training));
  if (r.Has("reward")) E2_RETURN_IF_ERROR(ParseReward(r.At("reward"), &c.reward));
  if (r.Has("variant")) E2_RETURN_IF_ERROR(ParseVariant(r.At("variant"), &c.variant));
  if (r.Has("checkpoint")) E2_RETURN_IF_ERROR(ParseCk(r.At("checkpoint"), &c.checkpoint));
  E2_RETURN_IF_ERROR(r.Finish());
  E2_RETURN_IF_ERROR(c.Validate());
  return c;
}

absl::Status LearnerConfig::Validate() const {
  const auto& cp = contact_predictor;
  if (cp.fp.size() != cp.sa.size())
    return absl::InvalidArgumentError(absl::StrCat("contact_predictor.fp: needs one level per SA level (", cp.sa.size(),
                                                   "), got ", cp.fp.size()));
  int prev = observation.object_points;
  for (size_t i = 0; i < cp.sa.size(); ++i) {
    if (cp.sa[i].npoint > prev)
      return absl::InvalidArgumentError(absl::StrCat("contact_predictor.sa[", i, "].npoint: must be <= ", prev,
                                                     " (the previous level's points), got ", cp.sa[i].npoint));
    prev = cp.sa[i].npoint;
  }
  const auto& ac = actor_critic;
  if (ac.pool_max_channels > ac.point_mlp.back())
    return absl::InvalidArgumentError(absl::StrCat("actor_critic.pool_max_channels: must be <= point_mlp's last width ",
                                                   ac.point_mlp.back()));
  if (ppo.lr_min > ppo.lr_max) return absl::InvalidArgumentError("ppo.lr_min: must be <= ppo.lr_max");
  if (cp_training.scale_min > cp_training.scale_max)
    return absl::InvalidArgumentError("cp_training.scale_min: must be <= cp_training.scale_max");
  return absl::OkStatus();
}

namespace {

// The variant section; the warm-start keys only when it is on, so that
// checkpoints written before the option existed still compare equal.
json VariantJson(const VariantConfig& v) {
  json j = {{"mode", v.mode}, {"use_mpo", v.use_mpo}, {"use_mpr", v.use_mpr},
            {"affordance_channel", v.affordance_channel}, {"multi_task", v.multi_task},
            {"num_tasks", v.num_tasks}, {"two_stage_rl_iterations", v.two_stage_rl_iterations},
            {"two_stage_cp_rounds", v.two_stage_cp_rounds}};
  if (v.warm_start_iterations > 0) {
    j["warm_start_iterations"] = v.warm_start_iterations;
    j["warm_start_epochs"] = v.warm_start_epochs;
    j["bc_coef"] = v.bc_coef;
    j["warm_start_dagger"] = v.warm_start_dagger;
    j["handoff_lr"] = v.handoff_lr;
    j["handoff_critic_iterations"] = v.handoff_critic_iterations;
    j["handoff_minibatches"] = v.handoff_minibatches;
    j["handoff_epochs"] = v.handoff_epochs;
    j["bc_aux_coef"] = v.bc_aux_coef;
    j["warm_start_final_lr"] = v.warm_start_final_lr;
    j["warm_start_weight_ema"] = v.warm_start_weight_ema;
    if (v.demo_replay_capacity > 0) {
      j["demo_replay_capacity"] = v.demo_replay_capacity;
      j["demo_replay_coef"] = v.demo_replay_coef;
      j["demo_replay_batch"] = v.demo_replay_batch;
      if (v.warm_start_replay_batch > 0) j["warm_start_replay_batch"] = v.warm_start_replay_batch;
    }
  }
  return j;
}

}  // namespace

json LearnerConfig::ToJson() const {
  json sa = json::array();
  for (const auto& l : contact_predictor.sa)
    sa.push_back({{"npoint", l.npoint}, {"radius", l.radius}, {"k", l.k}, {"mlp", l.mlp}});
  const auto& o = observation;
  const auto& cp = contact_predictor;
  const auto& ac = actor_critic;
  const auto& p = ppo;
  const auto& cb = contact_buffer;
  const auto& ct = cp_training;
  const auto& v = variant;
  json out = json{
      {"task", task},
      {"seed", seed},
      {"threads", threads},
      {"update_threads", update_threads},
      {"device", device},
      {"observation", {{"object_points", o.object_points}, {"finger_points", o.finger_points},
                       {"state_dim", o.state_dim}, {"sim_state_dims", o.sim_state_dims}, {"clip", o.clip},
                       {"mp_window", o.mp_window}}},
      {"contact_predictor", {{"sa", sa}, {"fp", cp.fp}, {"head_width", cp.head_width},
                             {"leaky_relu_slope", cp.leaky_relu_slope}, {"normalize_xyz", cp.normalize_xyz},
                             {"bn_momentum", cp.bn_momentum}, {"bn_eps", cp.bn_eps}}},
      {"actor_critic", {{"point_mlp", ac.point_mlp}, {"pool_max_channels", ac.pool_max_channels},
                        {"global_mlp", ac.global_mlp}, {"head_mlp", ac.head_mlp}, {"action_dim", ac.action_dim},
                        {"init_log_std", ac.init_log_std}, {"critic_backbone_grad", ac.critic_backbone_grad}}},
      {"ppo", {{"num_envs", p.num_envs}, {"horizon", p.horizon}, {"minibatches", p.minibatches},
               {"epochs", p.epochs}, {"clip", p.clip}, {"lr", p.lr}, {"adaptive_kl", p.adaptive_kl},
               {"kl_high", p.kl_high}, {"kl_low", p.kl_low}, {"lr_factor", p.lr_factor}, {"lr_min", p.lr_min},
               {"lr_max", p.lr_max}, {"gamma", p.gamma}, {"lambda", p.lambda}, {"entropy_coef", p.entropy_coef},
               {"value_coef", p.value_coef}, {"max_grad_norm", p.max_grad_norm},
               {"normalize_advantages", p.normalize_advantages}, {"bootstrap_timeouts", p.bootstrap_timeouts},
               {"clip_actions", p.clip_actions}, {"reward_scale", p.reward_scale}, {"act_chunk", p.act_chunk},
               {"micro_batch", p.micro_batch}, {"micro_batch_threads", p.micro_batch_threads},
               {"lag_correction", p.lag_correction}}},
      {"contact_buffer", {{"capacity", cb.capacity}, {"eviction", cb.eviction}, {"gt_radius", cb.gt_radius},
                          {"gt_eps", cb.gt_eps}, {"gt_normalization", cb.gt_normalization}}},
      {"cp_training", {{"success_gate", ct.success_gate}, {"epochs", ct.epochs},
                       {"minibatch_objects", ct.minibatch_objects}, {"scale_min", ct.scale_min},
                       {"scale_max", ct.scale_max}, {"lr", ct.lr}, {"loss_weight", ct.loss_weight},
                       {"weight_decay", ct.weight_decay}, {"success_ema", ct.success_ema}}},
      {"reward", {{"mpr_coef", reward.mpr_coef}, {"mpr_threshold", reward.mpr_threshold}}},
      {"variant", VariantJson(v)},
      {"checkpoint", {{"keep_last", checkpoint.keep_last}, {"every_iterations", checkpoint.every_iterations}}},
  };
  if (!o.previous_actions) out["observation"]["previous_actions"] = false;  // only when off: older files compare equal
  if (ct.success_signal != "final_step") out["cp_training"]["success_signal"] = ct.success_signal;  // likewise
  if (p.eval_weight_ema > 0) out["ppo"]["eval_weight_ema"] = p.eval_weight_ema;  // likewise
  if (ct.success_signal == "moved") out["cp_training"]["moved_threshold"] = ct.moved_threshold;
  if (ac.value_norm) {  // likewise
    out["actor_critic"]["value_norm"] = true;
    out["actor_critic"]["value_norm_decay"] = ac.value_norm_decay;
  }
  if (o.episode_progress_steps > 0) out["observation"]["episode_progress_steps"] = o.episode_progress_steps;  // likewise
  return out;
}

}  // namespace e2eaff::learner
