#include "server/eval_metrics.h"

#include <algorithm>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace e2eaff::server {

double SuccessRate(int successes, int episodes) {
  if (episodes <= 0) return 0.0;
  return static_cast<double>(std::clamp(successes, 0, episodes)) / episodes;
}

double AverageSuccessRate(const std::vector<ObjectEvalResult>& objects) {
  if (objects.empty()) return 0.0;
  double sum = 0;
  for (const auto& o : objects) sum += o.success_rate;
  return sum / static_cast<double>(objects.size());
}

double MasterPercentage(const std::vector<ObjectEvalResult>& objects, double threshold) {
  if (objects.empty()) return 0.0;
  int n = 0;
  for (const auto& o : objects) n += o.success_rate >= threshold ? 1 : 0;
  return static_cast<double>(n) / static_cast<double>(objects.size());
}

namespace {

// Groups by key(object) (empty keys left out), in order of first appearance.
template <typename Key>
std::vector<GroupEvalResult> GroupBy(const std::vector<ObjectEvalResult>& objects, double mp_threshold, Key key) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<ObjectEvalResult>> groups;
  for (const auto& o : objects) {
    const std::string& k = key(o);
    if (k.empty()) continue;
    if (groups.find(k) == groups.end()) order.push_back(k);
    groups[k].push_back(o);
  }
  std::vector<GroupEvalResult> out;
  for (const std::string& name : order) {
    const std::vector<ObjectEvalResult>& g = groups[name];
    GroupEvalResult s;
    s.name = name;
    s.objects = static_cast<int>(g.size());
    for (const auto& o : g) s.episodes += o.episodes, s.successes += o.successes;
    s.average_success_rate = AverageSuccessRate(g);
    s.master_percentage = MasterPercentage(g, mp_threshold);
    out.push_back(s);
  }
  return out;
}

nlohmann::json GroupsToJson(const std::vector<GroupEvalResult>& groups, const char* name_key) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& s : groups) {
    out.push_back({{name_key, s.name},
                   {"objects", s.objects},
                   {"episodes", s.episodes},
                   {"successes", s.successes},
                   {"AR", s.average_success_rate},
                   {"MP", s.master_percentage}});
  }
  return out;
}

}  // namespace

void FinalizeEvalResult(EvalResult* r) {
  for (auto& o : r->objects) o.success_rate = SuccessRate(o.successes, o.episodes);
  r->average_success_rate = AverageSuccessRate(r->objects);
  r->master_percentage = MasterPercentage(r->objects, r->mp_threshold);
  r->by_subcategory =
      GroupBy(r->objects, r->mp_threshold, [](const ObjectEvalResult& o) -> const std::string& { return o.subcategory; });
  r->by_handle_kind =
      GroupBy(r->objects, r->mp_threshold, [](const ObjectEvalResult& o) -> const std::string& { return o.handle_kind; });
}

nlohmann::json EvalResultToJson(const EvalResult& r) {
  nlohmann::json objs = nlohmann::json::array();
  for (const auto& o : r.objects) {
    nlohmann::json jo = {{"object_id", o.object_id},
                         {"episodes", o.episodes},
                         {"successes", o.successes},
                         {"success_rate", o.success_rate}};
    if (!o.subcategory.empty()) jo["subcategory"] = o.subcategory;
    if (!o.handle_kind.empty()) jo["handle_kind"] = o.handle_kind;
    objs.push_back(std::move(jo));
  }
  return {{"task", r.task},
          {"split", r.split},
          {"checkpoint", r.checkpoint},
          {"rounds", r.rounds},
          {"replicas", r.replicas},
          {"seed", r.seed},
          {"objects", objs},
          {"AR", r.average_success_rate},
          {"MP", r.master_percentage},
          {"mp_threshold", r.mp_threshold},
          {"by_subcategory", GroupsToJson(r.by_subcategory, "subcategory")},
          {"by_handle_kind", GroupsToJson(r.by_handle_kind, "handle_kind")},
          {"wall_seconds", r.wall_seconds},
          {"env_steps", r.env_steps}};
}

namespace {
template <typename T>
absl::Status Field(const nlohmann::json& j, const std::string& where, const char* key, T* out, bool required) {
  auto it = j.find(key);
  if (it == j.end()) {
    return required ? absl::InvalidArgumentError(absl::StrCat(where, key, ": missing")) : absl::OkStatus();
  }
  try {
    *out = it->get<T>();
  } catch (const nlohmann::json::exception&) {
    return absl::InvalidArgumentError(absl::StrCat(where, key, ": wrong type (", it->type_name(), ")"));
  }
  return absl::OkStatus();
}
}  // namespace

absl::StatusOr<EvalResult> EvalResultFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("evaluation result: must be a JSON object");
  EvalResult r;
  for (absl::Status st : {Field(j, "", "task", &r.task, true), Field(j, "", "split", &r.split, true),
                          Field(j, "", "checkpoint", &r.checkpoint, false),
                          Field(j, "", "rounds", &r.rounds, false), Field(j, "", "replicas", &r.replicas, false),
                          Field(j, "", "seed", &r.seed, false),
                          Field(j, "", "mp_threshold", &r.mp_threshold, false),
                          Field(j, "", "wall_seconds", &r.wall_seconds, false),
                          Field(j, "", "env_steps", &r.env_steps, false)}) {
    if (!st.ok()) return st;
  }
  auto objs = j.find("objects");
  if (objs == j.end() || !objs->is_array()) return absl::InvalidArgumentError("objects: missing or not an array");
  for (size_t i = 0; i < objs->size(); ++i) {
    const nlohmann::json& o = (*objs)[i];
    const std::string where = absl::StrCat("objects[", i, "].");
    if (!o.is_object()) return absl::InvalidArgumentError(absl::StrCat("objects[", i, "]: must be an object"));
    ObjectEvalResult out;
    for (absl::Status st : {Field(o, where, "object_id", &out.object_id, true),
                            Field(o, where, "episodes", &out.episodes, true),
                            Field(o, where, "successes", &out.successes, true),
                            Field(o, where, "subcategory", &out.subcategory, false),
                            Field(o, where, "handle_kind", &out.handle_kind, false)}) {
      if (!st.ok()) return st;
    }
    if (out.episodes < 0 || out.successes < 0 || out.successes > out.episodes) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "successes: must be in [0, episodes], got ", out.successes, " of ", out.episodes));
    }
    r.objects.push_back(std::move(out));
  }
  FinalizeEvalResult(&r);  // recomputed, never trusted from the file
  return r;
}

std::string FormatEvalTable(const EvalResult& r) {
  size_t w = 6, ws = 11;
  for (const auto& o : r.objects) w = std::max(w, o.object_id.size()), ws = std::max(ws, o.subcategory.size());
  std::string s = absl::StrFormat("%s, %s split, %d rounds x %d replicas, %s\n", r.task, r.split, r.rounds,
                                  r.replicas, r.checkpoint);
  absl::StrAppendFormat(&s, "%-*s  %-*s  %8s  %9s  %7s\n", static_cast<int>(w), "object", static_cast<int>(ws),
                        "subcategory", "episodes", "successes", "rate %");
  for (const auto& o : r.objects) {
    absl::StrAppendFormat(&s, "%-*s  %-*s  %8d  %9d  %7.1f\n", static_cast<int>(w), o.object_id,
                          static_cast<int>(ws), o.subcategory.empty() ? "-" : o.subcategory, o.episodes,
                          o.successes, 100.0 * o.success_rate);
  }
  absl::StrAppendFormat(&s, "AR %.1f %%  MP %.1f %%  (%zu objects, MP threshold %.2f)\n",
                        100.0 * r.average_success_rate, 100.0 * r.master_percentage, r.objects.size(),
                        r.mp_threshold);
  for (const auto* groups : {&r.by_subcategory, &r.by_handle_kind}) {
    for (const auto& b : *groups) {
      absl::StrAppendFormat(&s, "  %-*s  AR %5.1f %%  MP %5.1f %%  (%d objects)\n", static_cast<int>(ws), b.name,
                            100.0 * b.average_success_rate, 100.0 * b.master_percentage, b.objects);
    }
  }
  return s;
}

}  // namespace e2eaff::server
