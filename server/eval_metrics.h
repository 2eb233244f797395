// Evaluation arithmetic and tables (method.md §10), free of gRPC, LibTorch and
// Simbody so the server, the CLI and tests share it.
//
// Contract:
//  - An episode succeeds when the task criterion held at ANY of its steps.
//  - Per object: success_rate = successes / episodes (episodes = rounds x
//    replicas when nothing failed); an object without episodes has rate 0
//    and is still counted.
//  - AR (average success rate) = mean of the per-object rates;
//    MP (master percentage) = share of objects with rate >= mp_threshold
//    (0.5 by default). Both are fractions in [0, 1]; 0 for no objects.
//  - Per subcategory (objects with a non-empty subcategory, in order of
//    first appearance): the same AR and MP over that subcategory's objects;
//    per handle kind (assets::HandleKindOf: "horizontal_bar", "vertical_bar",
//    "knob", "none", "other"; objects with a non-empty one) likewise.
//  - Results serialise to / from JSON (EvalResultToJson / EvalResultFromJson;
//    the reader rejects missing or ill-typed fields naming them) and format
//    as a plain-text table.
// Plain values; thread-compatible.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace e2eaff::server {

struct ObjectEvalResult {
  std::string object_id;
  int episodes = 0;
  int successes = 0;
  double success_rate = 0;  // successes / episodes (0 without episodes)
  std::string subcategory;  // "one_door_left", ...; empty when unknown to the source
  std::string handle_kind;  // "vertical_bar", ...; empty when unknown to the source
};

// AR and MP over one group of objects: a subcategory or a handle kind.
struct GroupEvalResult {
  std::string name;
  int objects = 0, episodes = 0, successes = 0;
  double average_success_rate = 0;  // AR over the group's objects
  double master_percentage = 0;     // MP over them
};

struct EvalResult {
  std::string task;          // "push_drawer", ...
  std::string split;         // "train" | "test"
  std::string checkpoint;    // what was evaluated (path or "policy:zero")
  int rounds = 0, replicas = 0;
  uint64_t seed = 0;
  std::vector<ObjectEvalResult> objects;
  double average_success_rate = 0;  // AR
  double master_percentage = 0;     // MP
  double mp_threshold = 0.5;
  std::vector<GroupEvalResult> by_subcategory;   // derived, FinalizeEvalResult
  std::vector<GroupEvalResult> by_handle_kind;   // derived, FinalizeEvalResult
  double wall_seconds = 0;
  int64_t env_steps = 0;
};

double SuccessRate(int successes, int episodes);
double AverageSuccessRate(const std::vector<ObjectEvalResult>& objects);
double MasterPercentage(const std::vector<ObjectEvalResult>& objects, double threshold = 0.5);
// Fills success_rate of every object, then AR, MP, by_subcategory and
// by_handle_kind.
void FinalizeEvalResult(EvalResult* result);

nlohmann::json EvalResultToJson(const EvalResult& r);
absl::StatusOr<EvalResult> EvalResultFromJson(const nlohmann::json& j);
// "object  subcategory  episodes  successes  rate" rows, AR and MP (percent),
// then one AR / MP line per subcategory and per handle kind when any object
// names one.
std::string FormatEvalTable(const EvalResult& r);

}  // namespace e2eaff::server
