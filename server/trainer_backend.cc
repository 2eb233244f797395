#include "server/trainer_backend.h"

#include <limits>

#include "absl/strings/str_cat.h"

namespace e2eaff::server {

namespace {

learner::Pose ToPose(const v1::Pose& p) {
  learner::Pose out;
  out.position = Eigen::Vector3f(p.px(), p.py(), p.pz());
  out.orientation = Eigen::Quaternionf(p.qw(), p.qx(), p.qy(), p.qz()).normalized();
  return out;
}

nlohmann::json StatsToJson(const learner::UpdateStats& s) {
  return nlohmann::json{{"samples", s.samples},
                        {"policy_loss", s.policy_loss},
                        {"value_loss", s.value_loss},
                        {"value_norm_mean", s.value_norm_mean},
                        {"value_norm_std", s.value_norm_std},
                        {"entropy", s.entropy},
                        {"kl", s.kl},
                        {"lr", s.lr},
                        {"clip_fraction", s.clip_fraction},
                        {"mean_reward", s.mean_reward},
                        {"cp_trained", s.cp_trained},
                        {"cp_steps", s.cp_steps},
                        {"cp_loss", s.cp_loss},
                        {"cp_lr", s.cp_lr},
                        {"buffer_fill", s.buffer_fill},
                        {"mean_success_train", s.mean_success},
                        {"stage", s.stage},
                        {"ppo_seconds", s.ppo_seconds},
                        {"cp_seconds", s.cp_seconds},
                        {"map_seconds", s.map_seconds},
                        {"update_seconds", s.update_seconds},
                        {"assemble_seconds", s.assemble_seconds},
                        {"act_seconds", s.act_seconds},
                        {"act_cpu_seconds", s.act_cpu_seconds},
                        {"ppo_cpu_seconds", s.ppo_cpu_seconds},
                        {"cp_cpu_seconds", s.cp_cpu_seconds},
                        {"policy_lag_mean", s.policy_lag_mean},
                        {"policy_lag_max", s.policy_lag_max},
                        {"first_ratio_dev_current", s.first_ratio_dev_current},
                        {"first_ratio_dev_lagged", s.first_ratio_dev_lagged},
                        {"behaviour_weight_min", s.behaviour_weight_min},
                        {"behaviour_weight_max", s.behaviour_weight_max},
                        {"scripted_samples", s.scripted_samples},
                        {"bc_loss", s.bc_loss},
                        {"labelled_samples", s.labelled_samples},
                        {"bc_aux_loss", s.bc_aux_loss},
                        {"demo_replay_size", s.demo_replay_size},
                        {"demo_samples", s.demo_samples},
                        {"demo_loss", s.demo_loss},
                        {"nonfinite_steps", s.nonfinite_steps}};
}

void ToReleased(const learner::ActResult& r, std::vector<ReleasedAction>* released) {
  released->clear();
  for (size_t i = 0; i < r.slot.size(); ++i) {
    if (!r.acted[i]) continue;
    ReleasedAction a;
    a.slot_id = r.slot[i];
    a.action.assign(r.actions[i].begin(), r.actions[i].end());
    released->push_back(std::move(a));
  }
}

}  // namespace

learner::EnvState ToLearnerState(const v1::EnvObservation& obs, int episode_step) {
  learner::EnvState st;
  st.episode_step = episode_step;
  st.object = ToPose(obs.object_pose());
  st.part = ToPose(obs.part_pose());
  st.finger1 = ToPose(obs.finger1_pose());
  st.finger2 = ToPose(obs.finger2_pose());
  st.root_position = Eigen::Vector3f(obs.root_x(), obs.root_y(), obs.root_z());
  st.hand_tip = Eigen::Vector3f(obs.hand_tip_x(), obs.hand_tip_y(), obs.hand_tip_z());
  for (int i = 0; i < obs.state_size() && i < static_cast<int>(st.state.size()); ++i) {
    st.state[i] = obs.state(i);
  }
  return st;
}

absl::Status LockedTrainerBackend::Process(const std::vector<SlotReport>& reports,
                                     std::vector<Decision>* decisions) {
  learner::StepBatch batch;
  batch.envs.reserve(reports.size());
  for (const SlotReport& r : reports) {
    const v1::EnvStep& e = *r.step;
    learner::EnvStep s;
    s.slot = r.slot_id;
    s.object = r.object_index;
    s.now = ToLearnerState(e.obs(), e.episode_step());
    if (e.has_outcome()) {
      s.task_reward = e.reward();
      s.done = e.done();
      s.timeout = e.timeout();
      s.success = e.success();
      s.part_displacement = e.part_displacement();
      s.from_demo = e.episode_from_demo();
      if (e.scripted_action_size() > 0) {  // validated: the wire's action width
        s.has_scripted_action = true;
        s.script_applied = e.script_applied();
        for (int i = 0; i < e.scripted_action_size() && i < static_cast<int>(s.scripted_action.size()); ++i)
          s.scripted_action[i] = e.scripted_action(i);
      }
      if (e.done()) {
        s.has_terminal = true;
        // Episodes end only by the step limit: the counter of the state that
        // ended one reached episode_length (progress 1).
        s.terminal = ToLearnerState(e.terminal(), std::numeric_limits<int>::max());
      }
      const auto& c = e.contacts_in_part();
      for (int i = 0; i + 2 < c.values_size(); i += 3) {
        s.contacts_in_part.emplace_back(c.values(i), c.values(i + 1), c.values(i + 2));
      }
    }
    batch.envs.push_back(std::move(s));
  }
  std::lock_guard<std::mutex> lock(*mu_);
  auto result = trainer_->Act(batch);
  if (!result.ok()) return result.status();
  decisions->assign(reports.size(), Decision{});
  for (size_t i = 0; i < reports.size(); ++i) {
    Decision& d = (*decisions)[i];
    d.acted = result->acted[i] != 0;
    if (d.acted) d.action.assign(result->actions[i].begin(), result->actions[i].end());
  }
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> LockedTrainerBackend::Update(std::vector<ReleasedAction>* released) {
  std::lock_guard<std::mutex> lock(*mu_);
  auto result = trainer_->Update();
  if (!result.ok()) return result.status();
  ToReleased(result->released, released);
  return StatsToJson(result->stats);
}

void LockedTrainerBackend::SetUpdateDoneCallback(std::function<void()> callback) {
  std::lock_guard<std::mutex> lock(*mu_);
  trainer_->SetUpdateDoneCallback(std::move(callback));
}

absl::Status LockedTrainerBackend::StartUpdate(std::vector<ReleasedAction>* released) {
  std::lock_guard<std::mutex> lock(*mu_);
  auto result = trainer_->StartUpdate();
  if (!result.ok()) return result.status();
  ToReleased(*result, released);
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> LockedTrainerBackend::FinishUpdate() {
  std::lock_guard<std::mutex> lock(*mu_);
  auto result = trainer_->FinishUpdate();
  if (!result.ok()) return result.status();
  return StatsToJson(result->stats);
}

void LockedTrainerBackend::DropSlots(const std::vector<int>& slot_ids) {
  std::lock_guard<std::mutex> lock(*mu_);
  trainer_->DropSlots(std::vector<int32_t>(slot_ids.begin(), slot_ids.end()));
}

}  // namespace e2eaff::server
