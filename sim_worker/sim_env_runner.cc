#include "sim_worker/sim_env_runner.h"

#include <iostream>

#include <algorithm>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "assets/partnet_loader.h"
#include "sim_worker/config.h"
#include "sim_worker/controllers.h"
#include "sim_worker/episode.h"
#include "sim_worker/stepper.h"

namespace e2eaff::sim {

namespace {

void ToWire(const Pose& p, v1::Pose* out) {
  out->set_px(static_cast<float>(p.position.x()));
  out->set_py(static_cast<float>(p.position.y()));
  out->set_pz(static_cast<float>(p.position.z()));
  const Eigen::Quaterniond q = p.rotation.normalized();
  out->set_qw(static_cast<float>(q.w()));
  out->set_qx(static_cast<float>(q.x()));
  out->set_qy(static_cast<float>(q.y()));
  out->set_qz(static_cast<float>(q.z()));
}

void ToWire(const Observation& o, v1::EnvObservation* out) {
  for (int i = 0; i < kStateFilledDims; ++i) out->add_state(o.state[i]);
  ToWire(o.object, out->mutable_object_pose());
  ToWire(o.part, out->mutable_part_pose());
  ToWire(o.hand, out->mutable_hand_pose());
  ToWire(o.finger1, out->mutable_finger1_pose());
  ToWire(o.finger2, out->mutable_finger2_pose());
  out->set_root_x(static_cast<float>(o.root_position.x()));
  out->set_root_y(static_cast<float>(o.root_position.y()));
  out->set_root_z(static_cast<float>(o.root_position.z()));
  out->set_hand_tip_x(static_cast<float>(o.hand_tip.position.x()));
  out->set_hand_tip_y(static_cast<float>(o.hand_tip.position.y()));
  out->set_hand_tip_z(static_cast<float>(o.hand_tip.position.z()));
  out->set_joint_q(static_cast<float>(o.q));
  out->set_joint_qdot(static_cast<float>(o.qdot));
}

absl::StatusOr<Task> TaskOf(v1::Task t) {
  switch (t) {
    case v1::TASK_CLOSE_DOOR: return ParseTask("close_door");
    case v1::TASK_OPEN_DOOR: return ParseTask("open_door");
    case v1::TASK_PUSH_DRAWER: return ParseTask("push_drawer");
    case v1::TASK_PULL_DRAWER: return ParseTask("pull_drawer");
    default: return absl::InvalidArgumentError("assignment.task is unspecified");
  }
}

// The env spec of `task`: the JSON an assignment sent for it, with the task
// field set to the task (the assignment's task wins over the JSON's).
absl::StatusOr<EnvConfig> EnvConfigOf(Task task, const std::string& json, const std::string& field) {
  nlohmann::json cfg = nlohmann::json::parse(json.empty() ? "{}" : json, nullptr, false);
  if (cfg.is_discarded() || !cfg.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is not a JSON object"));
  }
  if (!cfg.contains("task")) cfg["task"] = nlohmann::json::object();
  if (!cfg["task"].is_object()) return absl::InvalidArgumentError(absl::StrCat(field, ": task must be an object"));
  cfg["task"]["task"] = TaskName(task);
  auto env_cfg = EnvConfig::FromJson(cfg);
  if (!env_cfg.ok()) return absl::InvalidArgumentError(absl::StrCat(field, ": ", env_cfg.status().message()));
  return env_cfg;
}

// Environments of every task an assignment names: one Stepper per task (a
// Stepper runs one EnvConfig), slots mapped to (group, index in group).
class SimEnvRunner final : public EnvRunner {
 public:
  SimEnvRunner(int threads, EpisodeRecording recording) : threads_(threads), recording_(std::move(recording)) {}

  int action_dim() const override { return kJointActionDim; }

  absl::Status Configure(const v1::Assignment& a,
                         const std::map<std::string, std::string>& asset_dirs) override {
    groups_.clear();
    slot_to_env_.clear();
    slot_order_.clear();
    recorders_.clear();
    scripts_.clear();
    script_rng_.clear();
    for (const auto& slot : a.slots()) script_rng_.emplace(slot.slot_id(), std::mt19937_64(SplitMix64(slot.seed() ^ 0x5C12)));
    if (a.slots_size() == 0) return absl::OkStatus();
    auto configs = TaskConfigs(a);
    if (!configs.ok()) return configs.status();
    // Slots in assignment order, grouped by task (groups in first-seen order).
    std::map<int, int> group_of_task;
    std::vector<std::vector<int>> members;
    for (int i = 0; i < a.slots_size(); ++i) {
      const int t = a.slots(i).task() == v1::TASK_UNSPECIFIED ? a.task() : a.slots(i).task();
      if (!configs->count(t)) {
        return absl::InvalidArgumentError(absl::StrCat("assignment.slots[", i, "].task ", v1::Task_Name(
                                                           static_cast<v1::Task>(t)), " has no env config"));
      }
      auto [it, fresh] = group_of_task.emplace(t, static_cast<int>(members.size()));
      if (fresh) members.emplace_back();
      members[it->second].push_back(i);
    }
    // Built apart and swapped in, so a failed assignment leaves no half-built group.
    std::vector<std::unique_ptr<Stepper>> groups(members.size());
    std::map<int, std::pair<int, int>> slot_to_env;
    for (auto& [t, g] : group_of_task) {
      std::vector<std::shared_ptr<const assets::TaskObject>> objects;
      for (int i : members[g]) {
        auto obj = ObjectOf(a.slots(i), asset_dirs);
        if (!obj.ok()) return obj.status();
        objects.push_back(*obj);
      }
      StepperOptions so;
      so.threads = threads_;
      so.auto_reset = true;
      so.record_link_poses = Recording();
      auto stepper = Stepper::Create(objects, configs->at(t), a.slots(members[g][0]).seed(), so);
      if (!stepper.ok()) return stepper.status();
      if (configs->at(t).reset.demo_start_share > 0) {
        std::cerr << "[worker] demo starts: " << (*stepper)->demo_envs() << " of " << (*stepper)->size()
                  << " environments have a successful scripted demonstration (share "
                  << configs->at(t).reset.demo_start_share << ")\n";
      }
      groups[g] = std::move(*stepper);
      for (size_t k = 0; k < members[g].size(); ++k) {
        const v1::EnvironmentSlot& slot = a.slots(members[g][k]);
        slot_to_env[slot.slot_id()] = {g, static_cast<int>(k)};
        Env& env = groups[g]->env(static_cast<int>(k));
        env.Reset(slot.seed());
        if (configs->at(t).reset.stagger_first_episode) {
          const int length = configs->at(t).task.episode_length;
          const int offset = static_cast<int>(SplitMix64(slot.seed() ^ 0x57A6) % static_cast<uint64_t>(length));
          if (auto st = env.SetStepCount(offset); !st.ok()) return st;
        }
        if (Recording()) recorders_[slot.slot_id()].Begin(groups[g]->env(static_cast<int>(k)), slot.seed());
      }
    }
    groups_ = std::move(groups);
    slot_to_env_ = std::move(slot_to_env);
    for (const auto& slot : a.slots()) slot_order_.push_back(slot.slot_id());
    return absl::OkStatus();
  }

  absl::Status ResetAll(std::vector<v1::EnvStep>* reports) override {
    reports->clear();
    for (int sid : slot_order_) {
      const auto [g, i] = slot_to_env_.at(sid);
      v1::EnvStep e;
      e.set_slot_id(sid);
      e.set_episode_step(groups_[g]->env(i).step_count());  // a staggered first episode's offset
      ToWire(groups_[g]->env(i).observation(), e.mutable_obs());
      reports->push_back(std::move(e));
    }
    return absl::OkStatus();
  }

  absl::Status Step(const std::vector<int>& slot_ids, const std::vector<float>& actions,
                    const std::vector<int>& reset_ids, const ScriptedSteps& script,
                    std::vector<v1::EnvStep>* reports) override {
    const bool scripted = script.report;
    reports->clear();
    if (groups_.empty()) return absl::FailedPreconditionError("no environments are configured");
    std::vector<std::vector<float>> labels(scripted ? slot_ids.size() : 0);
    std::vector<uint8_t> applied(slot_ids.size(), 0);
    // Per group: the envs to step, their actions and their position in the request.
    std::vector<std::vector<int>> envs(groups_.size()), order(groups_.size());
    std::vector<std::vector<double>> act(groups_.size());
    for (size_t k = 0; k < slot_ids.size(); ++k) {
      auto it = slot_to_env_.find(slot_ids[k]);
      if (it == slot_to_env_.end()) {
        return absl::InvalidArgumentError(absl::StrCat("server sent an action for unknown slot ", slot_ids[k]));
      }
      const auto [g, i] = it->second;
      envs[g].push_back(i);
      order[g].push_back(static_cast<int>(k));
      // The wire carries kJointActionDim floats per slot; a mode may use fewer.
      const int dim = groups_[g]->action_dim();
      if (scripted) {
        auto a = ScriptedAction(slot_ids[k], groups_[g]->env(i));
        if (!a.ok()) return a.status();
        labels[k].assign(a->begin(), a->end());
        labels[k].resize(kJointActionDim, 0.f);
        std::uniform_real_distribution<float> u(0.f, 1.f);
        if (u(script_rng_[slot_ids[k]]) < script.applied_share) {
          applied[k] = 1;
          act[g].insert(act[g].end(), a->begin(), a->end());
          continue;
        }
      }
      for (int d = 0; d < dim; ++d) act[g].push_back(actions[k * kJointActionDim + d]);
    }
    std::vector<v1::EnvStep> stepped(slot_ids.size());
    for (size_t g = 0; g < groups_.size(); ++g) {
      if (envs[g].empty()) continue;
      std::vector<StepResult> results;
      if (auto st = groups_[g]->StepSome(envs[g], act[g], &results); !st.ok()) return st;
      for (size_t j = 0; j < envs[g].size(); ++j) {
        const int k = order[g][j];
        stepped[k] = ToReport(slot_ids[k], results[j], groups_[g]->env(envs[g][j]));
        if (scripted) {
          for (float v : labels[k]) stepped[k].add_scripted_action(v);
          stepped[k].set_script_applied(applied[k] != 0);
        }
        if (results[j].done) scripts_.erase(slot_ids[k]);  // the next episode starts the script afresh
        if (Recording()) Record(slot_ids[order[g][j]], std::move(results[j]), groups_[g]->env(envs[g][j]));
      }
    }
    for (auto& e : stepped) reports->push_back(std::move(e));
    for (int sid : reset_ids) {
      auto it = slot_to_env_.find(sid);
      if (it == slot_to_env_.end()) {
        return absl::InvalidArgumentError(absl::StrCat("server asked to reset unknown slot ", sid));
      }
      v1::EnvStep e;
      e.set_slot_id(sid);
      Env& env = groups_[it->second.first]->env(it->second.second);
      ToWire(env.Reset(), e.mutable_obs());
      scripts_.erase(sid);
      if (Recording()) recorders_[sid].Begin(env, 0);
      reports->push_back(std::move(e));
    }
    return absl::OkStatus();
  }

 private:
  // The slot's scripted controller (made at its first scripted step of an
  // episode, so a script always starts with its approach phase) acting on env.
  absl::StatusOr<std::vector<double>> ScriptedAction(int slot_id, const Env& env) {
    if (env.config().control.mode != ControlMode::kEndEffector) {
      return absl::InvalidArgumentError(absl::StrCat(
          "server asked for scripted actions (learner.variant.warm_start_iterations) but slot ", slot_id,
          " runs sim.control.mode=joint; the scripts need end_effector"));
    }
    auto it = scripts_.find(slot_id);
    if (it == scripts_.end()) {
      const std::string& name = env.config().task.warm_start_script;
      Script script = DefaultScript(env.config().task.task);
      if (name != "default") {
        auto parsed = ParseScript(name);  // the config parser allows only script names
        if (!parsed.ok()) return parsed.status();
        script = *parsed;
      }
      it = scripts_.emplace(slot_id, MakeScriptedController(script)).first;
      it->second->Reset();
    }
    return it->second->Act(env);
  }

  // The env spec of every task of the assignment, by v1::Task value.
  static absl::StatusOr<std::map<int, EnvConfig>> TaskConfigs(const v1::Assignment& a) {
    std::map<int, EnvConfig> out;
    auto task = TaskOf(a.task());
    if (!task.ok()) return task.status();
    auto main = EnvConfigOf(*task, a.env_config_json(), "assignment.env_config_json");
    if (!main.ok()) return main.status();
    out.emplace(a.task(), *main);
    for (int i = 0; i < a.task_env_configs_size(); ++i) {
      const v1::TaskEnvConfig& tc = a.task_env_configs(i);
      const std::string field = absl::StrCat("assignment.task_env_configs[", i, "]");
      auto t = TaskOf(tc.task());
      if (!t.ok()) return absl::InvalidArgumentError(absl::StrCat(field, ".task: ", t.status().message()));
      if (out.count(tc.task())) return absl::InvalidArgumentError(absl::StrCat(field, ".task is given twice"));
      auto c = EnvConfigOf(*t, tc.env_config_json(), field + ".env_config_json");
      if (!c.ok()) return c.status();
      out.emplace(tc.task(), *c);
    }
    return out;
  }

  absl::StatusOr<std::shared_ptr<const assets::TaskObject>> ObjectOf(
      const v1::EnvironmentSlot& slot, const std::map<std::string, std::string>& asset_dirs) {
    const std::string key = slot.asset_hash() + "/" + slot.target_link();
    auto it = objects_.find(key);
    if (it != objects_.end()) return it->second;
    auto dir = asset_dirs.find(slot.asset_hash());
    if (dir == asset_dirs.end()) return absl::InternalError(absl::StrCat("no local copy of asset ", slot.asset_hash()));
    assets::LoaderOptions opts;
    opts.only_link = slot.target_link();
    if (slot.scale() > 0) {
      opts.scale = slot.scale();
      opts.use_object_json_scale = false;
    }
    auto loaded = assets::LoadPartNetObject(dir->second, opts);
    if (!loaded.ok()) return loaded.status();
    if (loaded->objects.empty()) {
      return absl::DataLossError(absl::StrCat("asset ", slot.asset_hash(), " has no target link '",
                                              slot.target_link(), "'"));
    }
    if (loaded->objects.front().content_hash != slot.asset_hash()) {
      return absl::DataLossError(absl::StrCat("asset ", slot.asset_hash(), " arrived with content hash ",
                                              loaded->objects.front().content_hash));
    }
    return objects_.emplace(key, std::make_shared<const assets::TaskObject>(loaded->objects.front())).first->second;
  }

  static v1::EnvStep ToReport(int slot_id, const StepResult& r, const Env& env) {
    v1::EnvStep e;
    e.set_slot_id(slot_id);
    e.set_has_outcome(true);
    e.set_reward(static_cast<float>(r.reward));
    e.set_success(r.success);
    e.set_done(r.done);
    e.set_timeout(r.timeout);
    FillStepDiagnostics(r, &e);
    if (r.done) {
      ToWire(r.obs, e.mutable_terminal());
      ToWire(r.next_episode ? *r.next_episode : env.observation(), e.mutable_obs());
      e.set_episode_step(0);
    } else {
      ToWire(r.obs, e.mutable_obs());
      e.set_episode_step(r.step);
    }
    if (!r.contacts.empty()) {
      const size_t n = std::min<size_t>(r.contacts.size(), 64);
      auto* c = e.mutable_contacts_in_part();
      c->add_shape(static_cast<int64_t>(n));
      c->add_shape(3);
      for (size_t j = 0; j < n; ++j) {
        for (int d = 0; d < 3; ++d) c->add_values(static_cast<float>(r.contacts[j].point_in_part[d]));
      }
    }
    return e;
  }

  bool Recording() const { return !recording_.dir.empty() && written_ < recording_.limit; }

  // One step of a recorded slot; a finished episode is written and the
  // slot's next one (the env was reset already) begins.
  void Record(int slot_id, StepResult result, const Env& env) {
    EpisodeRecorder& rec = recorders_[slot_id];
    const bool done = result.done;
    rec.Add(std::move(result));
    if (!done) return;
    EpisodeRecord finished = rec.Finish();
    const std::string path = absl::StrCat(recording_.dir, "/", finished.object_id, "-slot", slot_id, "-ep",
                                          episodes_[slot_id]++, ".json");
    std::error_code ec;
    std::filesystem::create_directories(recording_.dir, ec);
    if (absl::Status st = WriteEpisode(finished, path); !st.ok()) {
      std::cerr << "[worker] episode recording: " << st.message() << "\n";
    } else {
      ++written_;
      std::cerr << "[worker] recorded " << path << " (" << (finished.success_any ? "success" : "no success") << ", "
                << written_ << "/" << recording_.limit << ")\n";
    }
    if (Recording()) rec.Begin(env, 0);
  }

  int threads_;
  EpisodeRecording recording_;
  std::map<int, EpisodeRecorder> recorders_;  // by slot (recording only)
  std::map<int, int> episodes_;               // episodes written per slot
  std::map<int, std::unique_ptr<Controller>> scripts_;  // by slot, for scripted steps
  std::map<int, std::mt19937_64> script_rng_;           // by slot: which scripted steps apply the script
  int written_ = 0;
  std::vector<std::unique_ptr<Stepper>> groups_;                              // one per task
  std::map<std::string, std::shared_ptr<const assets::TaskObject>> objects_;  // by hash/link
  std::map<int, std::pair<int, int>> slot_to_env_;                            // slot -> (group, env)
  std::vector<int> slot_order_;                                               // slots in assignment order
};

}  // namespace

void FillStepDiagnostics(const StepResult& r, v1::EnvStep* e) {
  const RewardTerms& t = r.terms;
  v1::RewardTerms* w = e->mutable_reward_terms();
  w->set_d(static_cast<float>(t.d));
  w->set_dist(static_cast<float>(t.dist));
  w->set_dist_term(static_cast<float>(t.dist_term));
  w->set_align_a(static_cast<float>(t.align_a));
  w->set_align_b(static_cast<float>(t.align_b));
  w->set_rot(static_cast<float>(t.rot));
  w->set_rot_term(static_cast<float>(t.rot_term));
  w->set_q_term(static_cast<float>(t.q_term));
  w->set_grip(static_cast<float>(t.grip));
  w->set_grip_term(static_cast<float>(t.grip_term));
  w->set_offset(static_cast<float>(t.offset));
  w->set_d_mp(static_cast<float>(t.d_mp));
  w->set_mpr_term(static_cast<float>(t.mpr_term));
  w->set_total(static_cast<float>(t.total));
  e->set_near_handle(r.near_handle);
  e->set_grasped(r.grasped);
  e->set_part_displacement(static_cast<float>(r.part_displacement));
  e->set_episode_from_demo(r.episode_from_demo);
}

std::unique_ptr<EnvRunner> MakeSimEnvRunner(int threads, EpisodeRecording recording) {
  return std::make_unique<SimEnvRunner>(threads, std::move(recording));
}

}  // namespace e2eaff::sim
