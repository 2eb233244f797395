#include "server/run_config.h"

#include "server/query_options.h"

#include <algorithm>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <type_traits>

#include "absl/strings/str_cat.h"
#include "server/json_integer.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace e2eaff::server {

absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open config '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json doc = nlohmann::json::parse(ss.str(), nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) {
    // Re-parse with exceptions only to get the position of the error.
    try {
      nlohmann::json again = nlohmann::json::parse(ss.str());
      (void)again;
    } catch (const nlohmann::json::parse_error& e) {
      return absl::InvalidArgumentError(absl::StrCat("config '", path, "' is not valid JSON: ", e.what()));
    }
    return absl::InvalidArgumentError(absl::StrCat("config '", path, "' is not valid JSON"));
  }
  if (!doc.is_object()) return absl::InvalidArgumentError(absl::StrCat("config '", path, "' must be a JSON object"));
  return doc;
}

absl::Status ApplyOverride(nlohmann::json& doc, const std::string& assignment) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    return absl::InvalidArgumentError(absl::StrCat("override '", assignment, "' must be path=value"));
  }
  // The document is written back as JSON (config.json, checkpoints), and
  // nlohmann's dump() throws on invalid UTF-8, which a JSON file cannot hold
  // but a command-line argument can.
  try {
    (void)nlohmann::json(assignment).dump();
  } catch (const nlohmann::json::exception&) {
    return absl::InvalidArgumentError("override is not valid UTF-8");
  }
  const std::string path = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
  if (value.is_discarded()) value = text;  // a bare string
  nlohmann::json* node = &doc;
  std::vector<std::string> parts = absl::StrSplit(path, '.');
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!node->is_object()) {
      return absl::InvalidArgumentError(absl::StrCat("override '", path, "': '", parts[i], "' is not a section"));
    }
    node = &(*node)[parts[i]];
    if (node->is_null()) *node = nlohmann::json::object();
  }
  // The last section too: "server.listen.port=1" must not index a string
  // (nlohmann throws type_error there, which ended the process).
  if (!node->is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("override '", path, "': '",
                                                   parts.size() >= 2 ? parts[parts.size() - 2] : std::string(),
                                                   "' is not a section"));
  }
  (*node)[parts.back()] = value;
  return absl::OkStatus();
}

namespace {

class Reader {
 public:
  Reader(const nlohmann::json& obj, std::string prefix) : obj_(obj), prefix_(std::move(prefix)) {}

  template <typename T>
  absl::Status Get(const char* key, T* out) {
    seen_.insert(key);
    auto it = obj_.find(key);
    if (it == obj_.end()) return absl::OkStatus();
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      // Integers only, and within T: nlohmann's get<int>() of 1e300 is
      // undefined behaviour and of 4294967297 silently gives 1.
      if (!it->is_number_integer()) {
        return absl::InvalidArgumentError(
            absl::StrCat(prefix_, key, " must be an integer, got ", it->type_name(), " ",
                         it->dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)));
      }
      if (!JsonIntegerFits<T>(*it)) {
        return absl::InvalidArgumentError(absl::StrCat(prefix_, key, " = ", it->dump(), " is outside [",
                                                       std::numeric_limits<T>::min(), ", ",
                                                       std::numeric_limits<T>::max(), "]"));
      }
    }
    try {
      *out = it->get<T>();
    } catch (const nlohmann::json::exception&) {
      return absl::InvalidArgumentError(absl::StrCat(prefix_, key, " has the wrong type (", it->type_name(), ")"));
    }
    return absl::OkStatus();
  }
  absl::Status Section(const char* key, nlohmann::json* out) {
    seen_.insert(key);
    auto it = obj_.find(key);
    if (it == obj_.end()) return absl::OkStatus();
    if (!it->is_object()) return absl::InvalidArgumentError(absl::StrCat(prefix_, key, " must be an object"));
    *out = *it;
    return absl::OkStatus();
  }
  absl::Status NoUnknownKeys() const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      if (seen_.count(it.key()) == 0) {
        return absl::InvalidArgumentError(absl::StrCat("unknown config key '", prefix_, it.key(), "'"));
      }
    }
    return absl::OkStatus();
  }

 private:
  const nlohmann::json& obj_;
  std::string prefix_;
  std::set<std::string> seen_;
};

#define E2EAFF_RETURN_IF_ERROR(expr) \
  do {                               \
    absl::Status _st = (expr);       \
    if (!_st.ok()) return _st;       \
  } while (0)

absl::Status Check(bool ok, const std::string& what) {
  return ok ? absl::OkStatus() : absl::InvalidArgumentError(what);
}

}  // namespace

absl::StatusOr<RunConfig> RunConfigFromJson(const nlohmann::json& doc) {
  if (!doc.is_object()) return absl::InvalidArgumentError("config must be a JSON object");
  RunConfig c;
  c.raw = doc;
  Reader top(doc, "");
  nlohmann::json tasks_json;
  E2EAFF_RETURN_IF_ERROR(top.Get("tasks", &tasks_json));
  auto tasks = ParseTaskList(tasks_json);
  if (!tasks.ok()) return tasks.status();
  if (!tasks->empty() && !doc.contains("task")) c.task_name = TaskName(tasks->front());
  E2EAFF_RETURN_IF_ERROR(top.Get("task", &c.task_name));
  auto task = ParseTask(c.task_name);
  if (!task.ok()) return absl::InvalidArgumentError(absl::StrCat("task: ", task.status().message()));
  c.task = *task;
  c.tasks = tasks->empty() ? std::vector<v1::Task>{c.task} : *tasks;
  if (std::find(c.tasks.begin(), c.tasks.end(), c.task) == c.tasks.end()) {
    return absl::InvalidArgumentError(absl::StrCat("task: '", c.task_name, "' is not one of tasks"));
  }
  // The stored document names the task it resolved to (the default or
  // tasks[0] when absent), so tools reading config.json see the same task.
  c.raw["task"] = c.task_name;
  E2EAFF_RETURN_IF_ERROR(top.Get("seed", &c.seed));
  E2EAFF_RETURN_IF_ERROR(top.Get("replicas", &c.replicas));
  E2EAFF_RETURN_IF_ERROR(top.Section("sim", &c.sim));
  E2EAFF_RETURN_IF_ERROR(top.Section("clouds", &c.clouds));
  E2EAFF_RETURN_IF_ERROR(top.Section("learner", &c.learner));
  nlohmann::json cat = nlohmann::json::object(), srv = nlohmann::json::object();
  E2EAFF_RETURN_IF_ERROR(top.Section("catalogue", &cat));
  E2EAFF_RETURN_IF_ERROR(top.Section("server", &srv));
  E2EAFF_RETURN_IF_ERROR(top.Get("description", &c.description));
  E2EAFF_RETURN_IF_ERROR(top.NoUnknownKeys());

  Reader rc(cat, "catalogue.");
  E2EAFF_RETURN_IF_ERROR(rc.Get("dir", &c.catalogue_dir));
  E2EAFF_RETURN_IF_ERROR(rc.Get("seed", &c.catalogue_seed));
  E2EAFF_RETURN_IF_ERROR(rc.Get("split", &c.train_split));
  E2EAFF_RETURN_IF_ERROR(rc.Get("max_objects", &c.max_objects));
  E2EAFF_RETURN_IF_ERROR(rc.Get("select", &c.select));
  E2EAFF_RETURN_IF_ERROR(rc.NoUnknownKeys());

  Reader rs(srv, "server.");
  E2EAFF_RETURN_IF_ERROR(rs.Get("listen", &c.listen));
  E2EAFF_RETURN_IF_ERROR(rs.Get("max_batch_delay_ms", &c.max_batch_delay_ms));
  E2EAFF_RETURN_IF_ERROR(rs.Get("worker_timeout_s", &c.worker_timeout_s));
  E2EAFF_RETURN_IF_ERROR(rs.Get("envs_per_worker", &c.envs_per_worker));
  E2EAFF_RETURN_IF_ERROR(rs.Get("worker_threads", &c.worker_threads));
  E2EAFF_RETURN_IF_ERROR(rs.Get("min_workers_to_start", &c.min_workers_to_start));
  E2EAFF_RETURN_IF_ERROR(rs.Get("start_grace_s", &c.start_grace_s));
  E2EAFF_RETURN_IF_ERROR(rs.Get("checkpoint_every", &c.checkpoint_every));
  E2EAFF_RETURN_IF_ERROR(rs.Get("keep_checkpoints", &c.keep_checkpoints));
  E2EAFF_RETURN_IF_ERROR(rs.Get("max_iterations", &c.max_iterations));
  E2EAFF_RETURN_IF_ERROR(rs.Get("time_budget_s", &c.time_budget_s));
  E2EAFF_RETURN_IF_ERROR(rs.Get("learner_threads", &c.learner_threads));
  E2EAFF_RETURN_IF_ERROR(rs.Get("schedule", &c.schedule));
  E2EAFF_RETURN_IF_ERROR(rs.Get("max_query_points", &c.max_query_points));
  E2EAFF_RETURN_IF_ERROR(rs.Section("query", &c.query));
  E2EAFF_RETURN_IF_ERROR(rs.NoUnknownKeys());
  if (auto q = QueryBatchOptions::FromJson(c.query); !q.ok()) return q.status();

  E2EAFF_RETURN_IF_ERROR(Check(c.train_split == "train" || c.train_split == "test" || c.train_split == "all" ||
                                   c.train_split == "train+test",
                               "catalogue.split must be train, test, all or train+test"));
  E2EAFF_RETURN_IF_ERROR(Check(c.max_objects >= 0, "catalogue.max_objects must be >= 0"));
  E2EAFF_RETURN_IF_ERROR(Check(c.select == "first" || c.select == "stratified",
                               "catalogue.select must be \"first\" or \"stratified\", got \"" + c.select + "\""));
  E2EAFF_RETURN_IF_ERROR(Check(c.replicas >= 1 && c.replicas <= 1024, "replicas must be in [1, 1024]"));
  E2EAFF_RETURN_IF_ERROR(Check(!c.listen.empty(), "server.listen must not be empty"));
  E2EAFF_RETURN_IF_ERROR(Check(c.max_batch_delay_ms >= 0 && c.max_batch_delay_ms <= 10000,
                               "server.max_batch_delay_ms must be in [0, 10000]"));
  E2EAFF_RETURN_IF_ERROR(Check(c.worker_timeout_s > 0, "server.worker_timeout_s must be > 0"));
  E2EAFF_RETURN_IF_ERROR(Check(c.envs_per_worker >= 1 && c.envs_per_worker <= 1024,
                               "server.envs_per_worker must be in [1, 1024]"));
  E2EAFF_RETURN_IF_ERROR(Check(c.worker_threads >= 1, "server.worker_threads must be >= 1"));
  E2EAFF_RETURN_IF_ERROR(Check(c.min_workers_to_start >= 1, "server.min_workers_to_start must be >= 1"));
  E2EAFF_RETURN_IF_ERROR(Check(c.start_grace_s >= 0, "server.start_grace_s must be >= 0"));
  E2EAFF_RETURN_IF_ERROR(Check(c.checkpoint_every >= 1, "server.checkpoint_every must be >= 1"));
  E2EAFF_RETURN_IF_ERROR(Check(c.keep_checkpoints >= 1, "server.keep_checkpoints must be >= 1"));
  E2EAFF_RETURN_IF_ERROR(Check(c.max_iterations >= 0, "server.max_iterations must be >= 0"));
  E2EAFF_RETURN_IF_ERROR(Check(c.time_budget_s >= 0, "server.time_budget_s must be >= 0"));
  E2EAFF_RETURN_IF_ERROR(Check(c.learner_threads >= 1 && c.learner_threads <= 256,
                               "server.learner_threads must be in [1, 256]"));
  E2EAFF_RETURN_IF_ERROR(Check(c.schedule == "sync" || c.schedule == "overlapped",
                               "server.schedule must be \"sync\" or \"overlapped\", got \"" + c.schedule + "\""));
  E2EAFF_RETURN_IF_ERROR(Check(c.max_query_points >= 16, "server.max_query_points must be >= 16"));
  return c;
}

}  // namespace e2eaff::server
