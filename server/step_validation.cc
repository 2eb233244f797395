#include "server/step_validation.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace e2eaff::server {
namespace {

absl::Status Bad(int index, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("envs[", index, "].", what));
}

absl::Status CheckPose(const v1::Pose& p, const char* name, int index, float max_abs) {
  const float v[7] = {p.px(), p.py(), p.pz(), p.qw(), p.qx(), p.qy(), p.qz()};
  const char* comp[7] = {"px", "py", "pz", "qw", "qx", "qy", "qz"};
  for (int i = 0; i < 7; ++i) {
    if (!std::isfinite(v[i])) return Bad(index, absl::StrCat(name, ".", comp[i], " is not finite"));
  }
  for (int i = 0; i < 3; ++i) {
    if (std::fabs(v[i]) > max_abs) {
      return Bad(index, absl::StrCat(name, ".", comp[i], " = ", v[i], " exceeds |", max_abs, "| m"));
    }
  }
  double n2 = 0;
  for (int i = 3; i < 7; ++i) n2 += double(v[i]) * v[i];
  if (std::fabs(n2 - 1.0) > 1e-3) {
    return Bad(index, absl::StrCat(name, " quaternion has norm ", std::sqrt(n2), ", expected 1"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateObservation(const v1::EnvObservation& o, const StepLimits& limits,
                                 int index, const char* name) {
  const std::string prefix = absl::StrCat(name, ".");
  if (o.state_size() != limits.state_dim) {
    return Bad(index, absl::StrCat(prefix, "state has ", o.state_size(), " values, expected ",
                                   limits.state_dim));
  }
  for (int i = 0; i < o.state_size(); ++i) {
    if (!std::isfinite(o.state(i))) return Bad(index, absl::StrCat(prefix, "state[", i, "] is not finite"));
  }
  struct NamedPose { const v1::Pose& pose; const char* name; };
  for (const NamedPose& np : {NamedPose{o.object_pose(), "object_pose"},
                              NamedPose{o.part_pose(), "part_pose"},
                              NamedPose{o.hand_pose(), "hand_pose"},
                              NamedPose{o.finger1_pose(), "finger1_pose"},
                              NamedPose{o.finger2_pose(), "finger2_pose"}}) {
    const std::string pname = prefix + np.name;
    if (auto st = CheckPose(np.pose, pname.c_str(), index, limits.max_abs_coordinate_m); !st.ok()) {
      return st;
    }
  }
  const float scalars[] = {o.root_x(), o.root_y(), o.root_z(), o.hand_tip_x(), o.hand_tip_y(),
                           o.hand_tip_z(), o.joint_q(), o.joint_qdot()};
  const char* names[] = {"root_x", "root_y", "root_z", "hand_tip_x", "hand_tip_y",
                         "hand_tip_z", "joint_q", "joint_qdot"};
  for (int i = 0; i < 8; ++i) {
    if (!std::isfinite(scalars[i])) return Bad(index, absl::StrCat(prefix, names[i], " is not finite"));
    if (std::fabs(scalars[i]) > limits.max_abs_coordinate_m) {
      return Bad(index, absl::StrCat(prefix, names[i], " = ", scalars[i], " exceeds |",
                                     limits.max_abs_coordinate_m, "|"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateEnvStep(const v1::EnvStep& s, const StepLimits& limits, int index) {
  if (s.slot_id() < 0) return Bad(index, "slot_id is negative");
  if (s.episode_step() < 0 || s.episode_step() > limits.max_episode_step) {
    return Bad(index, absl::StrCat("episode_step = ", s.episode_step(), " outside [0, ",
                                   limits.max_episode_step, "]"));
  }
  if (!s.has_obs()) return Bad(index, "obs is missing");
  if (auto st = ValidateObservation(s.obs(), limits, index, "obs"); !st.ok()) return st;
  const auto& c = s.contacts_in_part();
  if (!s.has_outcome()) {
    if (s.done() || s.timeout() || s.success() || s.reward() != 0.0f || c.values_size() != 0 ||
        s.scripted_action_size() != 0 || s.script_applied()) {
      return Bad(index, "carries outcome fields but has_outcome is false");
    }
    return absl::OkStatus();
  }
  if (!std::isfinite(s.reward()) || std::fabs(s.reward()) > limits.max_abs_reward) {
    return Bad(index, absl::StrCat("reward = ", s.reward(), " is not finite within |",
                                   limits.max_abs_reward, "|"));
  }
  if (s.timeout() && !s.done()) return Bad(index, "timeout is set but done is not");
  if (s.script_applied() && s.scripted_action_size() == 0) {
    return Bad(index, "script_applied is set but scripted_action is empty");
  }
  if (s.scripted_action_size() != 0) {
    if (s.scripted_action_size() != limits.action_dim) {
      return Bad(index, absl::StrCat("scripted_action has ", s.scripted_action_size(), " values, expected ",
                                     limits.action_dim));
    }
    for (int i = 0; i < s.scripted_action_size(); ++i) {
      if (!(std::fabs(s.scripted_action(i)) <= 1.0f)) {
        return Bad(index, absl::StrCat("scripted_action[", i, "] = ", s.scripted_action(i), " is not in [-1, 1]"));
      }
    }
  }
  if (!std::isfinite(s.part_displacement())) return Bad(index, "part_displacement is not finite");
  if (s.has_reward_terms()) {
    const v1::RewardTerms& t = s.reward_terms();
    const float terms[] = {t.d(), t.dist(), t.dist_term(), t.align_a(), t.align_b(), t.rot(), t.rot_term(),
                           t.q_term(), t.grip(), t.grip_term(), t.offset(), t.d_mp(), t.mpr_term(), t.total()};
    const char* names[] = {"d", "dist", "dist_term", "align_a", "align_b", "rot", "rot_term",
                           "q_term", "grip", "grip_term", "offset", "d_mp", "mpr_term", "total"};
    for (size_t i = 0; i < sizeof(terms) / sizeof(terms[0]); ++i) {
      if (!std::isfinite(terms[i])) {
        return Bad(index, absl::StrCat("reward_terms.", names[i], " is not finite"));
      }
    }
  }
  if (s.done()) {
    if (!s.has_terminal()) return Bad(index, "done is set but terminal is missing");
    if (auto st = ValidateObservation(s.terminal(), limits, index, "terminal"); !st.ok()) return st;
  }
  if (c.shape_size() != 0 || c.values_size() != 0) {
    if (c.shape_size() != 2 || c.shape(1) != 3 || c.shape(0) < 0 ||
        c.shape(0) > limits.max_contacts) {
      return Bad(index, absl::StrCat("contacts_in_part.shape must be [n, 3] with n <= ",
                                     limits.max_contacts, ", got [",
                                     absl::StrJoin(c.shape(), ", "), "]"));
    }
    if (c.values_size() != c.shape(0) * 3) {
      return Bad(index, absl::StrCat("contacts_in_part has ", c.values_size(),
                                     " values for shape [", c.shape(0), ", 3]"));
    }
    for (int i = 0; i < c.values_size(); ++i) {
      if (!std::isfinite(c.values(i)) || std::fabs(c.values(i)) > limits.max_abs_coordinate_m) {
        return Bad(index, absl::StrCat("contacts_in_part.values[", i, "] = ", c.values(i),
                                       " is not a finite coordinate within |",
                                       limits.max_abs_coordinate_m, "| m"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateFloatArray(const v1::FloatArray& a, const char* field, int rows, int cols) {
  if (a.shape_size() != 2 || a.shape(0) != rows || a.shape(1) != cols) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".shape must be [", rows, ", ", cols,
                                                   "], got [", absl::StrJoin(a.shape(), ", "), "]"));
  }
  if (a.values_size() != rows * cols) {
    return absl::InvalidArgumentError(absl::StrCat(field, " has ", a.values_size(),
                                                   " values, expected ", rows * cols));
  }
  for (int i = 0; i < a.values_size(); ++i) {
    if (!std::isfinite(a.values(i))) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".values[", i, "] is not finite"));
    }
  }
  return absl::OkStatus();
}

}  // namespace e2eaff::server
