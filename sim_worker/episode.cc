#include "sim_worker/episode.h"

#include <fstream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace e2eaff::sim {
namespace {

using nlohmann::json;

json PoseJson(const Pose& p) {
  return json::array({p.position.x(), p.position.y(), p.position.z(), p.rotation.w(),
                      p.rotation.x(), p.rotation.y(), p.rotation.z()});
}

json BoxJson(const assets::CollisionBox& b, const Eigen::Isometry3d& frame) {
  const Eigen::Isometry3d x = frame * b.box_in_frame;
  json r = json::array();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.push_back(x.linear()(i, j));
  return {{"center", {x.translation().x(), x.translation().y(), x.translation().z()}},
          {"rotation", r},
          {"half", {b.half_extents_m.x(), b.half_extents_m.y(), b.half_extents_m.z()}}};
}

json Geometry(const Env& env) {
  json g;
  g["body_boxes_world"] = json::array();
  for (const auto& b : env.object().body.boxes) g["body_boxes_world"].push_back(BoxJson(b, env.object_in_world()));
  g["target_boxes_part"] = json::array();
  for (const auto& b : env.object().target.boxes)
    g["target_boxes_part"].push_back(BoxJson(b, Eigen::Isometry3d::Identity()));
  g["robot_links"] = json::array();
  for (const auto& l : env.robot().links) {
    json caps = json::array();
    for (const auto& c : l.capsules)
      caps.push_back({c.a.x(), c.a.y(), c.a.z(), c.b.x(), c.b.y(), c.b.z(), c.radius_m});
    g["robot_links"].push_back({{"name", l.name}, {"capsules", caps}});
  }
  return g;
}

}  // namespace

absl::StatusOr<EpisodeRecord> RunEpisode(Env& env, Controller& controller, uint64_t seed) {
  EpisodeRecord rec;
  rec.task = TaskName(env.config().task.task);
  rec.object_id = env.object().id;
  rec.seed = seed;
  env.Reset(seed);
  controller.Reset();
  rec.geometry = Geometry(env);
  EpisodeStep first;
  first.result.obs = env.observation();
  first.link_poses = env.LinkPoses();
  rec.steps.push_back(first);
  for (int t = 0; t < env.config().task.episode_length; ++t) {
    const std::vector<double> a = controller.Act(env);
    EpisodeStep s;
    if (absl::Status st = env.Step(a, &s.result); !st.ok()) return st;
    s.link_poses = env.LinkPoses();
    rec.success_any = rec.success_any || s.result.success;
    rec.max_penetration_m = std::max(rec.max_penetration_m, s.result.max_penetration_m);
    const bool done = s.result.done;
    rec.steps.push_back(std::move(s));
    if (done) break;
  }
  return rec;
}

void EpisodeRecorder::Begin(const Env& env, uint64_t seed) {
  rec_ = EpisodeRecord{};
  rec_.task = TaskName(env.config().task.task);
  rec_.object_id = env.object().id;
  rec_.seed = seed;
  rec_.geometry = Geometry(env);
  EpisodeStep first;
  first.result.obs = env.observation();
  first.link_poses = env.LinkPoses();
  rec_.steps.push_back(std::move(first));
  active_ = true;
}

void EpisodeRecorder::Add(StepResult result) {
  if (!active_) return;
  EpisodeStep s;
  s.link_poses = std::move(result.link_poses);
  result.next_episode.reset();
  s.result = std::move(result);
  rec_.success_any = rec_.success_any || s.result.success;
  rec_.max_penetration_m = std::max(rec_.max_penetration_m, s.result.max_penetration_m);
  rec_.steps.push_back(std::move(s));
}

EpisodeRecord EpisodeRecorder::Finish() {
  active_ = false;
  return std::move(rec_);
}

json EpisodeToJson(const EpisodeRecord& rec) {
  json j;
  j["task"] = rec.task;
  j["object"] = rec.object_id;
  j["seed"] = rec.seed;
  j["success_any"] = rec.success_any;
  j["max_penetration_m"] = rec.max_penetration_m;
  j["geometry"] = rec.geometry;
  j["steps"] = json::array();
  for (const auto& s : rec.steps) {
    const StepResult& r = s.result;
    const Observation& o = r.obs;
    json links = json::array();
    for (const auto& p : s.link_poses) links.push_back(PoseJson(p));
    json contacts = json::array();
    for (const auto& c : r.contacts)
      contacts.push_back({c.point_in_part.x(), c.point_in_part.y(), c.point_in_part.z(),
                          static_cast<int>(c.part), c.normal_force_n});
    const RewardTerms& t = r.terms;
    j["steps"].push_back({{"step", r.step}, {"q", o.q}, {"qdot", o.qdot},
                          {"reward", r.reward},
                          {"terms", {{"d", t.d}, {"dist", t.dist_term}, {"rot", t.rot_term},
                                     {"q", t.q_term}, {"grip", t.grip_term}, {"offset", t.offset},
                                     {"mpr", t.mpr_term}}},
                          {"success", r.success}, {"done", r.done},
                          {"near_handle", r.near_handle}, {"grasped", r.grasped},
                          {"from_demo", r.episode_from_demo},
                          {"object", PoseJson(o.object)}, {"part", PoseJson(o.part)},
                          {"hand", PoseJson(o.hand)}, {"hand_tip", PoseJson(o.hand_tip)},
                          {"finger1", PoseJson(o.finger1)}, {"finger2", PoseJson(o.finger2)},
                          {"root", {o.root_position.x(), o.root_position.y(), o.root_position.z()}},
                          {"links", links}, {"contacts", contacts},
                          {"max_penetration_m", r.max_penetration_m},
                          {"state", std::vector<float>(o.state.begin(), o.state.end())}});
  }
  return j;
}

absl::Status WriteEpisode(const EpisodeRecord& rec, const std::string& path) {
  std::ofstream f(path);
  if (!f) return absl::InvalidArgumentError(absl::StrCat(path, ": cannot open for writing"));
  f << EpisodeToJson(rec).dump() << "\n";
  if (!f) return absl::InternalError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> ReadEpisodeJson(const std::string& path) {
  std::ifstream f(path);
  if (!f) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  json j = json::parse(f, nullptr, false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not valid JSON"));
  if (!j.contains("steps") || !j["steps"].is_array() || !j.contains("geometry"))
    return absl::InvalidArgumentError(absl::StrCat(path, ": missing 'steps' or 'geometry'"));
  return j;
}

}  // namespace e2eaff::sim
