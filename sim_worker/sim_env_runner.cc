#include "sim_worker/sim_env_runner.h"

#include <map>
#include <memory>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "assets/partnet_loader.h"
#include "sim_worker/config.h"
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

class SimEnvRunner final : public EnvRunner {
 public:
  explicit SimEnvRunner(int threads) : threads_(threads) {}

  int action_dim() const override { return kJointActionDim; }

  absl::Status Configure(const v1::Assignment& a,
                         const std::map<std::string, std::string>& asset_dirs) override {
    stepper_.reset();
    slot_to_env_.clear();
    env_slots_.clear();
    if (a.slots_size() == 0) return absl::OkStatus();
    auto task = TaskOf(a.task());
    if (!task.ok()) return task.status();
    nlohmann::json cfg = nlohmann::json::parse(a.env_config_json().empty() ? "{}" : a.env_config_json(),
                                               nullptr, false);
    if (cfg.is_discarded() || !cfg.is_object()) {
      return absl::InvalidArgumentError("assignment.env_config_json is not a JSON object");
    }
    if (!cfg.contains("task")) cfg["task"] = nlohmann::json::object();
    cfg["task"]["task"] = TaskName(*task);
    auto env_cfg = EnvConfig::FromJson(cfg);
    if (!env_cfg.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("assignment.env_config_json: ", env_cfg.status().message()));
    }
    std::vector<std::shared_ptr<const assets::TaskObject>> objects;
    for (const auto& slot : a.slots()) {
      const std::string key = slot.asset_hash() + "/" + slot.target_link();
      auto it = objects_.find(key);
      if (it == objects_.end()) {
        auto dir = asset_dirs.find(slot.asset_hash());
        if (dir == asset_dirs.end()) {
          return absl::InternalError(absl::StrCat("no local copy of asset ", slot.asset_hash()));
        }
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
        it = objects_.emplace(key, std::make_shared<const assets::TaskObject>(loaded->objects.front())).first;
      }
      objects.push_back(it->second);
    }
    StepperOptions so;
    so.threads = threads_;
    so.auto_reset = true;
    auto stepper = Stepper::Create(objects, *env_cfg, a.slots(0).seed(), so);
    if (!stepper.ok()) return stepper.status();
    stepper_ = std::move(*stepper);
    for (int i = 0; i < a.slots_size(); ++i) {
      slot_to_env_[a.slots(i).slot_id()] = i;
      env_slots_.push_back(a.slots(i).slot_id());
      stepper_->env(i).Reset(a.slots(i).seed());
    }
    return absl::OkStatus();
  }

  absl::Status ResetAll(std::vector<v1::EnvStep>* reports) override {
    reports->clear();
    if (!stepper_) return absl::OkStatus();
    for (int i = 0; i < stepper_->size(); ++i) {
      v1::EnvStep e;
      e.set_slot_id(env_slots_[i]);
      e.set_episode_step(0);
      ToWire(stepper_->env(i).observation(), e.mutable_obs());
      reports->push_back(std::move(e));
    }
    return absl::OkStatus();
  }

  absl::Status Step(const std::vector<int>& slot_ids, const std::vector<float>& actions,
                    const std::vector<int>& reset_ids, std::vector<v1::EnvStep>* reports) override {
    reports->clear();
    if (!stepper_) return absl::FailedPreconditionError("no environments are configured");
    const int dim = stepper_->action_dim();
    std::vector<int> envs;
    std::vector<double> act;
    for (size_t k = 0; k < slot_ids.size(); ++k) {
      auto it = slot_to_env_.find(slot_ids[k]);
      if (it == slot_to_env_.end()) {
        return absl::InvalidArgumentError(absl::StrCat("server sent an action for unknown slot ", slot_ids[k]));
      }
      envs.push_back(it->second);
      for (int d = 0; d < dim; ++d) act.push_back(actions[k * kJointActionDim + d]);
    }
    std::vector<StepResult> results;
    if (!envs.empty()) {
      if (auto st = stepper_->StepSome(envs, act, &results); !st.ok()) return st;
    }
    for (size_t k = 0; k < envs.size(); ++k) {
      const StepResult& r = results[k];
      v1::EnvStep e;
      e.set_slot_id(slot_ids[k]);
      e.set_has_outcome(true);
      e.set_reward(static_cast<float>(r.reward));
      e.set_success(r.success);
      e.set_done(r.done);
      e.set_timeout(r.timeout);
      if (r.done) {
        ToWire(r.obs, e.mutable_terminal());
        ToWire(r.next_episode ? *r.next_episode : stepper_->env(envs[k]).observation(), e.mutable_obs());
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
      reports->push_back(std::move(e));
    }
    for (int sid : reset_ids) {
      auto it = slot_to_env_.find(sid);
      if (it == slot_to_env_.end()) {
        return absl::InvalidArgumentError(absl::StrCat("server asked to reset unknown slot ", sid));
      }
      v1::EnvStep e;
      e.set_slot_id(sid);
      ToWire(stepper_->env(it->second).Reset(), e.mutable_obs());
      reports->push_back(std::move(e));
    }
    return absl::OkStatus();
  }

 private:
  int threads_;
  std::unique_ptr<Stepper> stepper_;
  std::map<std::string, std::shared_ptr<const assets::TaskObject>> objects_;  // by hash/link
  std::map<int, int> slot_to_env_;
  std::vector<int> env_slots_;
};

}  // namespace

std::unique_ptr<EnvRunner> MakeSimEnvRunner(int threads) {
  return std::make_unique<SimEnvRunner>(threads);
}

}  // namespace e2eaff::sim
