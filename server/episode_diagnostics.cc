#include "server/episode_diagnostics.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"

namespace e2eaff::server {

const char* const EpisodeDiagnostics::kTermNames[EpisodeDiagnostics::kTerms] = {
    "d",        "dist",      "dist_term", "align_a", "align_b", "rot",      "rot_term",
    "q_term",   "grip",      "grip_term", "offset",  "d_mp",    "mpr_term", "total"};

EpisodeDiagnostics::EpisodeDiagnostics(std::vector<DiagnosticsObject> objects) : objects_(std::move(objects)) {}

void EpisodeDiagnostics::Counts::Add(const Running& r, bool final_success) {
  ++episodes;
  near += r.near ? 1 : 0;
  grasp += r.grasp ? 1 : 0;
  moved += r.moved ? 1 : 0;
  success_any += r.success ? 1 : 0;
  success_final += final_success ? 1 : 0;
}

nlohmann::json EpisodeDiagnostics::Counts::Shares() const {
  const double n = static_cast<double>(episodes);
  nlohmann::json j = {{"episodes", episodes}};
  if (episodes == 0) return j;
  j["near_handle"] = near / n;
  j["grasp"] = grasp / n;
  j["moved"] = moved / n;
  j["success_any"] = success_any / n;
  j["success_final"] = success_final / n;
  return j;
}

void EpisodeDiagnostics::Terms::Add(const double* v) {
  ++steps;
  for (int i = 0; i < kTerms; ++i) sum[i] += v[i];
}

nlohmann::json EpisodeDiagnostics::Terms::Means() const {
  nlohmann::json j = nlohmann::json::object();
  if (steps == 0) return j;
  for (int i = 0; i < kTerms; ++i) j[kTermNames[i]] = sum[i] / static_cast<double>(steps);
  return j;
}

const std::string& EpisodeDiagnostics::KindOf(int object_index) const {
  static const std::string kUnknown = "unknown";
  if (object_index < 0 || object_index >= static_cast<int>(objects_.size())) return kUnknown;
  return objects_[object_index].handle_kind;
}

std::string EpisodeDiagnostics::IdOf(int object_index) const {
  if (object_index < 0 || object_index >= static_cast<int>(objects_.size())) return absl::StrCat("#", object_index);
  return objects_[object_index].id;
}

void EpisodeDiagnostics::Add(int slot_id, int object_index, const v1::EnvStep& e) {
  if (e.has_reward_terms()) {
    const v1::RewardTerms& t = e.reward_terms();
    const double v[kTerms] = {t.d(),        t.dist(),     t.dist_term(), t.align_a(), t.align_b(),
                              t.rot(),      t.rot_term(), t.q_term(),    t.grip(),    t.grip_term(),
                              t.offset(),   t.d_mp(),     t.mpr_term(),  t.total()};
    bool finite = true;
    for (double x : v) finite = finite && std::isfinite(x);
    if (finite) {
      terms_.Add(v);
      terms_by_handle_[KindOf(object_index)].Add(v);
    }
  }
  Running& r = running_[slot_id];
  r.near = r.near || e.near_handle();
  r.grasp = r.grasp || e.grasped();
  r.moved = r.moved || (std::isfinite(e.part_displacement()) && e.part_displacement() > kMovedThreshold);
  r.success = r.success || e.success();
  if (!e.done()) return;
  if (e.episode_from_demo()) {
    demo_.Add(r, e.success());
    r = Running{};
    return;
  }
  all_.Add(r, e.success());
  by_handle_[KindOf(object_index)].Add(r, e.success());
  by_object_[IdOf(object_index)].Add(r, e.success());
  r = Running{};
}

void EpisodeDiagnostics::ResetSlot(int slot_id) { running_.erase(slot_id); }

void EpisodeDiagnostics::WriteAndReset(nlohmann::json* row) {
  nlohmann::json& out = *row;
  if (all_.episodes > 0) {
    const nlohmann::json s = all_.Shares();
    out["episode_near_handle"] = s["near_handle"];
    out["episode_grasp"] = s["grasp"];
    out["episode_moved"] = s["moved"];
  }
  if (demo_.episodes > 0) {
    const nlohmann::json s = demo_.Shares();
    out["demo_episodes"] = demo_.episodes;
    out["demo_episode_success_any"] = s["success_any"];
    out["demo_episode_success_final"] = s["success_final"];
    out["demo_episode_grasp"] = s["grasp"];
  }
  demo_ = Counts{};
  if (terms_.steps > 0) out["reward_terms_mean"] = terms_.Means();
  nlohmann::json by_handle = nlohmann::json::object();
  std::set<std::string> kinds;
  for (const auto& [k, c] : by_handle_) kinds.insert(k);
  for (const auto& [k, t] : terms_by_handle_) kinds.insert(k);
  for (const std::string& k : kinds) {
    auto c = by_handle_.find(k);
    nlohmann::json j = c != by_handle_.end() ? c->second.Shares() : Counts{}.Shares();
    auto t = terms_by_handle_.find(k);
    if (t != terms_by_handle_.end() && t->second.steps > 0) j["reward_terms_mean"] = t->second.Means();
    by_handle[k] = std::move(j);
  }
  out["diagnostics_by_handle"] = std::move(by_handle);
  nlohmann::json by_object = nlohmann::json::object();
  for (const auto& [id, c] : by_object_) by_object[id] = c.Shares();
  out["diagnostics_by_object"] = std::move(by_object);
  all_ = Counts{};
  terms_ = Terms{};
  by_handle_.clear();
  terms_by_handle_.clear();
  by_object_.clear();
}

}  // namespace e2eaff::server
