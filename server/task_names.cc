#include "server/task_names.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace e2eaff::server {

absl::StatusOr<v1::Task> ParseTask(const std::string& name) {
  if (name == "close_door") return v1::TASK_CLOSE_DOOR;
  if (name == "open_door") return v1::TASK_OPEN_DOOR;
  if (name == "push_drawer") return v1::TASK_PUSH_DRAWER;
  if (name == "pull_drawer") return v1::TASK_PULL_DRAWER;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown task '", name, "'; expected close_door, open_door, push_drawer or pull_drawer"));
}

absl::StatusOr<std::vector<v1::Task>> ParseTaskList(const nlohmann::json& j) {
  std::vector<std::string> names;
  if (j.is_null()) return std::vector<v1::Task>{};
  if (j.is_string()) {
    const std::string v = j.get<std::string>();
    if (v == "all") {
      names = {"close_door", "open_door", "push_drawer", "pull_drawer"};
    } else {
      for (absl::string_view n : absl::StrSplit(v, ',', absl::SkipWhitespace())) {
        names.emplace_back(absl::StripAsciiWhitespace(n));
      }
    }
  } else if (j.is_array()) {
    for (const auto& e : j) {
      if (!e.is_string()) return absl::InvalidArgumentError("tasks: every entry must be a task name");
      names.push_back(e.get<std::string>());
    }
  } else {
    return absl::InvalidArgumentError("tasks: must be a list of task names, a comma list or \"all\"");
  }
  if (names.empty()) return absl::InvalidArgumentError("tasks: must name at least one task");
  std::vector<v1::Task> out;
  for (const std::string& n : names) {
    auto t = ParseTask(n);
    if (!t.ok()) return absl::InvalidArgumentError(absl::StrCat("tasks: ", t.status().message()));
    if (std::find(out.begin(), out.end(), *t) != out.end()) {
      return absl::InvalidArgumentError(absl::StrCat("tasks: '", n, "' is named twice"));
    }
    out.push_back(*t);
  }
  return out;
}

std::string TaskName(v1::Task task) {
  switch (task) {
    case v1::TASK_CLOSE_DOOR: return "close_door";
    case v1::TASK_OPEN_DOOR: return "open_door";
    case v1::TASK_PUSH_DRAWER: return "push_drawer";
    case v1::TASK_PULL_DRAWER: return "pull_drawer";
    case v1::TASK_UNSPECIFIED: return "unspecified";
    // A wire value outside the enum (proto3 enums are open): say which.
    default: return absl::StrCat("unknown task value ", static_cast<int>(task));
  }
}

}  // namespace e2eaff::server
