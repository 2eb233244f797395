#include "sim_worker/config.h"

#include <cmath>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace e2eaff::sim {
namespace {

using nlohmann::json;

// Reads the fields of one JSON object, remembering which keys were consumed
// and the first error (with the field's path).
class Fields {
 public:
  Fields(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) status_ = absl::InvalidArgumentError(absl::StrCat(path_, ": must be an object"));
  }
  void Num(const char* key, double* out, double lo, double hi) {
    const json* v = Take(key);
    if (v == nullptr) return;
    if (!v->is_number()) return Fail(key, "must be a number");
    const double x = v->get<double>();
    if (!std::isfinite(x) || x < lo || x > hi)
      return Fail(key, absl::StrCat("must be in [", lo, ", ", hi, "], got ", x));
    *out = x;
  }
  void Int(const char* key, int* out, int lo, int hi) {
    const json* v = Take(key);
    if (v == nullptr) return;
    if (!v->is_number_integer()) return Fail(key, "must be an integer");
    const long long x = v->get<long long>();
    if (x < lo || x > hi) return Fail(key, absl::StrCat("must be in [", lo, ", ", hi, "], got ", x));
    *out = static_cast<int>(x);
  }
  void Bool(const char* key, bool* out) {
    const json* v = Take(key);
    if (v == nullptr) return;
    if (!v->is_boolean()) return Fail(key, "must be true or false");
    *out = v->get<bool>();
  }
  void Str(const char* key, std::string* out, const std::set<std::string>& allowed) {
    const json* v = Take(key);
    if (v == nullptr) return;
    if (!v->is_string()) return Fail(key, "must be a string");
    const std::string s = v->get<std::string>();
    if (!allowed.empty() && allowed.count(s) == 0) {
      std::string list;
      for (const auto& a : allowed) absl::StrAppend(&list, list.empty() ? "" : ", ", a);
      return Fail(key, absl::StrCat("must be one of {", list, "}, got '", s, "'"));
    }
    *out = s;
  }
  const json* Section(const char* key) { return Take(key); }
  std::string Path(const char* key) const { return absl::StrCat(path_, ".", key); }
  void Merge(const absl::Status& s) {
    if (status_.ok() && !s.ok()) status_ = s;
  }
  absl::Status Finish() {
    if (!status_.ok()) return status_;
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (seen_.count(it.key()) == 0)
        return absl::InvalidArgumentError(absl::StrCat(path_, ".", it.key(), ": unknown key"));
    }
    return absl::OkStatus();
  }

 private:
  const json* Take(const char* key) {
    if (!status_.ok() || !j_.is_object()) return nullptr;
    seen_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  void Fail(const char* key, const std::string& msg) {
    if (status_.ok()) status_ = absl::InvalidArgumentError(absl::StrCat(path_, ".", key, ": ", msg));
  }
  const json& j_;
  std::string path_;
  std::set<std::string> seen_;
  absl::Status status_;
};

constexpr double kBig = 1e12;

}  // namespace

absl::StatusOr<Task> ParseTask(const std::string& name) {
  if (name == "close_door") return Task::kCloseDoor;
  if (name == "open_door") return Task::kOpenDoor;
  if (name == "push_drawer") return Task::kPushDrawer;
  if (name == "pull_drawer") return Task::kPullDrawer;
  return absl::InvalidArgumentError(absl::StrCat(
      "task: must be one of close_door, open_door, push_drawer, pull_drawer; got '", name, "'"));
}

const char* TaskName(Task t) {
  switch (t) {
    case Task::kCloseDoor: return "close_door";
    case Task::kOpenDoor: return "open_door";
    case Task::kPushDrawer: return "push_drawer";
    case Task::kPullDrawer: return "pull_drawer";
  }
  return "?";
}

bool IsDoorTask(Task t) { return t == Task::kCloseDoor || t == Task::kOpenDoor; }
bool IsCloseTask(Task t) { return t == Task::kCloseDoor || t == Task::kPushDrawer; }

TaskConfig TaskConfig::Defaults(Task task) {
  TaskConfig c;
  c.task = task;
  switch (task) {
    case Task::kCloseDoor:
      c.start_q = 0.3; c.dist_threshold = 0.1; c.q_weight = -10; c.reward_offset = 0;
      c.grip_weight = 0; c.mpr_weight = 0.1;
      break;
    case Task::kOpenDoor:
      c.start_q = 0.0; c.dist_threshold = 0.12; c.q_weight = 10; c.reward_offset = -0.75;
      c.grip_weight = 0.1; c.mpr_weight = 0.01;
      break;
    case Task::kPushDrawer:
      c.start_q = 0.2; c.dist_threshold = 0.1; c.q_weight = -10; c.reward_offset = 0;
      c.grip_weight = 0; c.mpr_weight = 0.01;
      break;
    case Task::kPullDrawer:
      c.start_q = 0.0; c.dist_threshold = 0.12; c.q_weight = 20; c.reward_offset = -0.75;
      c.grip_weight = 0; c.mpr_weight = 0.01;
      break;
  }
  return c;
}

absl::StatusOr<TaskConfig> TaskConfig::FromJson(const json& j, const std::string& path) {
  if (!j.is_object()) return absl::InvalidArgumentError(path + ": must be an object");
  auto it = j.find("task");
  if (it == j.end() || !it->is_string())
    return absl::InvalidArgumentError(path + ".task: required, a task name");
  auto task = ParseTask(it->get<std::string>());
  if (!task.ok()) return absl::InvalidArgumentError(path + "." + std::string(task.status().message()));
  TaskConfig c = Defaults(*task);
  Fields f(j, path);
  std::string ignored;
  f.Str("task", &ignored, {});
  f.Int("episode_length", &c.episode_length, 1, 1000000);
  f.Num("start_q", &c.start_q, 0, 10);
  f.Num("success_tolerance", &c.success_tolerance, 0, 10);
  f.Num("success_threshold", &c.success_threshold, 0, 10);
  f.Num("spring_stiffness", &c.spring_stiffness, 0, 1e6);
  f.Num("spring_cap", &c.spring_cap, 0, 1e6);
  f.Num("joint_friction", &c.joint_friction, 0, 1e6);
  f.Num("joint_friction_smoothing", &c.joint_friction_smoothing, 1e-6, 10);
  f.Num("dist_threshold", &c.dist_threshold, 0, 10);
  f.Num("rot_weight", &c.rot_weight, -kBig, kBig);
  f.Num("q_weight", &c.q_weight, -kBig, kBig);
  f.Num("reward_offset", &c.reward_offset, -kBig, kBig);
  f.Num("grip_weight", &c.grip_weight, -kBig, kBig);
  f.Num("mpr_weight", &c.mpr_weight, -kBig, kBig);
  f.Num("mpr_threshold", &c.mpr_threshold, 0, 10);
  f.Bool("stage_flag", &c.stage_flag);
  f.Str("shaping", &c.shaping, {"paper", "grasp_gated", "held"});
  f.Num("grasp_bonus", &c.grasp_bonus, -kBig, kBig);
  f.Str("warm_start_script", &c.warm_start_script, {"default", "push", "grasp_pull", "grasp_pull_feedback", "hook_pull"});
  if (absl::Status s = f.Finish(); !s.ok()) return s;
  return c;
}

EnvConfig EnvConfig::Defaults(Task task) {
  EnvConfig c;
  c.task = TaskConfig::Defaults(task);
  return c;
}

absl::StatusOr<EnvConfig> EnvConfig::FromJson(const json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("env: must be an object");
  auto it = j.find("task");
  if (it == j.end()) return absl::InvalidArgumentError("env.task: required section");
  auto task = TaskConfig::FromJson(*it, "env.task");
  if (!task.ok()) return task.status();
  EnvConfig c;
  c.task = *task;
  Fields top(j, "env");
  top.Section("task");
  if (const json* s = top.Section("control")) {
    Fields f(*s, top.Path("control"));
    std::string mode = c.control.mode == ControlMode::kJoint ? "joint" : "end_effector";
    f.Str("mode", &mode, {"joint", "end_effector"});
    c.control.mode = mode == "joint" ? ControlMode::kJoint : ControlMode::kEndEffector;
    f.Num("control_dt_s", &c.control.control_dt_s, 1e-4, 1.0);
    f.Num("action_scale", &c.control.action_scale, 0, 1e4);
    f.Num("pd_stiffness", &c.control.pd_stiffness, 0, 1e6);
    f.Num("pd_damping", &c.control.pd_damping, 0, 1e5);
    f.Bool("clamp_pd_to_effort", &c.control.clamp_pd_to_effort);
    f.Num("finger_effort_n", &c.control.finger_effort_n, 0, 1e3);
    f.Num("ee_max_linear_mps", &c.control.ee_max_linear_mps, 0, 100);
    f.Num("ee_max_angular_rps", &c.control.ee_max_angular_rps, 0, 100);
    f.Num("ik_damping", &c.control.ik_damping, 1e-6, 10);
    f.Num("ee_max_target_lead", &c.control.ee_max_target_lead, 1e-4, 10);
    f.Bool("binary_gripper", &c.control.binary_gripper);
    f.Num("ee_base_speed_mps", &c.control.ee_base_speed_mps, 0, 100);
    f.Num("velocity_obs_scale", &c.control.velocity_obs_scale, 0, 1e3);
    f.Num("obs_clip", &c.control.obs_clip, 0, 1e9);
    top.Merge(f.Finish());
  }
  if (const json* s = top.Section("physics")) {
    Fields f(*s, top.Path("physics"));
    PhysicsConfig& p = c.physics;
    f.Int("substeps", &p.substeps, 1, 1000);
    f.Num("contact_stiffness", &p.contact_stiffness, 1, 1e12);
    f.Num("contact_dissipation", &p.contact_dissipation, 0, 1e3);
    f.Num("friction", &p.friction, 0, 10);
    f.Num("friction_smoothing_mps", &p.friction_smoothing_mps, 1e-6, 10);
    f.Str("friction_model", &p.friction_model, {"regularized", "anchored"});
    f.Num("mesh_thickness_m", &p.mesh_thickness_m, 1e-5, 1);
    f.Num("arm_stop_stiffness", &p.arm_stop_stiffness, 0, 1e9);
    f.Num("arm_stop_damping", &p.arm_stop_damping, 0, 1e9);
    f.Num("finger_stop_stiffness", &p.finger_stop_stiffness, 0, 1e9);
    f.Num("finger_stop_damping", &p.finger_stop_damping, 0, 1e9);
    f.Num("base_stop_stiffness", &p.base_stop_stiffness, 0, 1e9);
    f.Num("base_stop_damping", &p.base_stop_damping, 0, 1e9);
    f.Num("part_stop_stiffness", &p.part_stop_stiffness, 0, 1e9);
    f.Num("part_stop_damping", &p.part_stop_damping, 0, 1e9);
    f.Num("stop_max_omega_h", &p.stop_max_omega_h, 0.01, 1.9);
    f.Num("contact_max_omega_h", &p.contact_max_omega_h, 0.01, 1.9);
    f.Bool("robot_gravity", &p.robot_gravity);
    f.Bool("part_gravity", &p.part_gravity);
    f.Num("gravity_mps2", &p.gravity_mps2, -100, 100);
    f.Num("part_density_kgpm3", &p.part_density_kgpm3, 1e-3, 1e5);
    f.Num("part_min_mass_kg", &p.part_min_mass_kg, 1e-3, 1e4);
    f.Bool("arm_links_collide", &p.arm_links_collide);
    f.Str("collision_source", &p.collision_source, {"auto", "boxes", "meshes"});
    top.Merge(f.Finish());
  }
  if (const json* s = top.Section("placement")) {
    Fields f(*s, top.Path("placement"));
    f.Num("reach_m", &c.placement.reach_m, 0, 2);
    f.Num("handle_height_m", &c.placement.handle_height_m, -2, 2);
    f.Num("offset_x_m", &c.placement.offset_x_m, -5, 5);
    f.Num("offset_y_m", &c.placement.offset_y_m, -5, 5);
    f.Num("offset_z_m", &c.placement.offset_z_m, -5, 5);
    top.Merge(f.Finish());
  }
  if (const json* s = top.Section("reset")) {
    Fields f(*s, top.Path("reset"));
    f.Num("pose_noise", &c.reset.pose_noise, 0, 1);
    f.Num("finger_noise_m", &c.reset.finger_noise_m, 0, 0.04);
    f.Num("demo_start_share", &c.reset.demo_start_share, 0, 1);
    f.Int("demo_tail_steps", &c.reset.demo_tail_steps, 0, 1000000);
    f.Int("demo_window_steps", &c.reset.demo_window_steps, 0, 1000000);
    f.Bool("stagger_first_episode", &c.reset.stagger_first_episode);
    top.Merge(f.Finish());
  }
  if (const json* s = top.Section("contacts")) {
    Fields f(*s, top.Path("contacts"));
    f.Bool("only_while_moving", &c.contacts.only_while_moving);
    f.Num("moving_qdot_threshold", &c.contacts.moving_qdot_threshold, 0, 100);
    top.Merge(f.Finish());
  }
  if (absl::Status s = top.Finish(); !s.ok()) return s;
  if (c.reset.demo_start_share > 0 && c.control.mode != ControlMode::kEndEffector)
    return absl::InvalidArgumentError(
        "env.reset.demo_start_share > 0 needs env.control.mode \"end_effector\" (the scripted demonstrations drive the hand)");
  return c;
}

json EnvConfig::ToJson() const {
  json j;
  const TaskConfig& t = task;
  j["task"] = {{"task", TaskName(t.task)}, {"episode_length", t.episode_length},
               {"start_q", t.start_q}, {"success_tolerance", t.success_tolerance},
               {"success_threshold", t.success_threshold},
               {"spring_stiffness", t.spring_stiffness}, {"spring_cap", t.spring_cap},
               {"joint_friction", t.joint_friction},
               {"joint_friction_smoothing", t.joint_friction_smoothing},
               {"dist_threshold", t.dist_threshold}, {"rot_weight", t.rot_weight},
               {"q_weight", t.q_weight}, {"reward_offset", t.reward_offset},
               {"grip_weight", t.grip_weight}, {"mpr_weight", t.mpr_weight},
               {"mpr_threshold", t.mpr_threshold}, {"stage_flag", t.stage_flag},
               {"shaping", t.shaping}, {"grasp_bonus", t.grasp_bonus},
               {"warm_start_script", t.warm_start_script}};
  const ControlConfig& c = control;
  j["control"] = {{"mode", c.mode == ControlMode::kJoint ? "joint" : "end_effector"},
                  {"control_dt_s", c.control_dt_s}, {"action_scale", c.action_scale},
                  {"pd_stiffness", c.pd_stiffness}, {"pd_damping", c.pd_damping},
                  {"clamp_pd_to_effort", c.clamp_pd_to_effort},
                  {"finger_effort_n", c.finger_effort_n},
                  {"ee_max_linear_mps", c.ee_max_linear_mps},
                  {"ee_max_angular_rps", c.ee_max_angular_rps}, {"ik_damping", c.ik_damping}, {"ee_max_target_lead", c.ee_max_target_lead},
                  {"binary_gripper", c.binary_gripper}, {"ee_base_speed_mps", c.ee_base_speed_mps},
                  {"velocity_obs_scale", c.velocity_obs_scale}, {"obs_clip", c.obs_clip}};
  const PhysicsConfig& p = physics;
  j["physics"] = {{"substeps", p.substeps}, {"contact_stiffness", p.contact_stiffness},
                  {"contact_dissipation", p.contact_dissipation}, {"friction", p.friction},
                  {"friction_smoothing_mps", p.friction_smoothing_mps},
                  {"friction_model", p.friction_model},
                  {"mesh_thickness_m", p.mesh_thickness_m},
                  {"arm_stop_stiffness", p.arm_stop_stiffness},
                  {"arm_stop_damping", p.arm_stop_damping},
                  {"finger_stop_stiffness", p.finger_stop_stiffness},
                  {"finger_stop_damping", p.finger_stop_damping},
                  {"base_stop_stiffness", p.base_stop_stiffness},
                  {"base_stop_damping", p.base_stop_damping},
                  {"part_stop_stiffness", p.part_stop_stiffness},
                  {"part_stop_damping", p.part_stop_damping},
                  {"stop_max_omega_h", p.stop_max_omega_h},
                  {"contact_max_omega_h", p.contact_max_omega_h},
                  {"robot_gravity", p.robot_gravity}, {"part_gravity", p.part_gravity},
                  {"gravity_mps2", p.gravity_mps2},
                  {"part_density_kgpm3", p.part_density_kgpm3},
                  {"part_min_mass_kg", p.part_min_mass_kg},
                  {"arm_links_collide", p.arm_links_collide},
                  {"collision_source", p.collision_source}};
  j["placement"] = {{"reach_m", placement.reach_m}, {"handle_height_m", placement.handle_height_m}, {"offset_x_m", placement.offset_x_m},
                    {"offset_y_m", placement.offset_y_m}, {"offset_z_m", placement.offset_z_m}};
  j["reset"] = {{"pose_noise", reset.pose_noise}, {"finger_noise_m", reset.finger_noise_m},
                {"demo_start_share", reset.demo_start_share}, {"demo_tail_steps", reset.demo_tail_steps},
                {"demo_window_steps", reset.demo_window_steps},
                {"stagger_first_episode", reset.stagger_first_episode}};
  j["contacts"] = {{"only_while_moving", contacts.only_while_moving},
                   {"moving_qdot_threshold", contacts.moving_qdot_threshold}};
  return j;
}

}  // namespace e2eaff::sim
