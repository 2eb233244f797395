// The run's task names: the four tasks of method.md §2 as v1::Task, and task
// lists ("all", a comma list or a JSON list of names) for multi-task runs.
// No LibTorch, so e2eaffctl shares it with the server.
//
// Contract: errors name the field ("tasks: ...") and the bad value.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "e2eaff/v1/common.pb.h"

namespace e2eaff::server {

absl::StatusOr<v1::Task> ParseTask(const std::string& name);
std::string TaskName(v1::Task task);
// "all", "close_door,push_drawer" or ["close_door", ...]; null gives {}.
// Names must be known and given once.
absl::StatusOr<std::vector<v1::Task>> ParseTaskList(const nlohmann::json& tasks);

}  // namespace e2eaff::server
