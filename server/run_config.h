// The configuration of one training run, read from a JSON file (configs/) with
// command-line overrides. The "sim" and "learner" sections are owned by their
// libraries and validated there; this file owns the rest.
//
// Contract: FromJson rejects unknown keys, values of the wrong type (integer
// fields take JSON integers that fit the field: 1.5, 1e300 and 4294967297 are
// errors for an int) and out-of-range values with a message naming the field
// path (e.g. "server.worker_timeout_s must be > 0").
// ApplyOverride("server.checkpoint_every=5") sets one dotted path to a JSON
// value (numbers, booleans, strings, or raw JSON) before validation; an
// assignment that is not valid UTF-8 is an error (the document must dump).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "e2eaff/v1/common.pb.h"
#include "server/task_names.h"

namespace e2eaff::server {

struct RunConfig {
  // The run's task; a multi-task run (the oracle of method.md §10) trains
  // one policy on every task of `tasks` (JSON: a list of task names or
  // "all"; default [task]; `task` defaults to tasks[0] and must be one of
  // them). Single-task code (queries, the CP, evaluation) uses `task`.
  v1::Task task = v1::TASK_PUSH_DRAWER;
  std::string task_name = "push_drawer";
  std::vector<v1::Task> tasks = {v1::TASK_PUSH_DRAWER};
  std::string description;  // free text
  // Objects: the catalogue directory (generated on first use when missing),
  // the split to train on and how many of its objects (0 = all); "train+test"
  // takes the first max_objects of each split (the multi-task oracle).
  std::string catalogue_dir = "runs/catalogue";
  uint64_t catalogue_seed = 1;
  std::string train_split = "train";
  int max_objects = 0;
  // Which max_objects of each split (assets::SelectUpTo): "first" (catalogue
  // order, i.e. one subcategory) or "stratified" (round-robin over the
  // subcategories). Also applies to "train+test".
  std::string select = "first";
  int replicas = 8;
  uint64_t seed = 1;

  std::string listen = "127.0.0.1:50051";
  int max_batch_delay_ms = 20;
  double worker_timeout_s = 60;
  int envs_per_worker = 64;      // for --spawn-workers
  int worker_threads = 1;        // for --spawn-workers
  int min_workers_to_start = 1;
  double start_grace_s = 10;
  int checkpoint_every = 10;     // iterations
  int keep_checkpoints = 3;
  int max_iterations = 0;        // 0 = no limit
  double time_budget_s = 0;      // 0 = no limit
  int learner_threads = 2;
  // "overlapped" (collect the next rollout while the update runs; policy lag
  // <= 1) or "sync" (the paper's schedule): server/rollout_schedule.cc.
  std::string schedule = "overlapped";
  int max_query_points = 16384;
  // server.query: batching of Affordance.Query (server/query_options.h,
  // QueryBatchOptions; validated here, e.g. --set server.query.max_delay_ms=5).
  nlohmann::json query = nlohmann::json::object();

  nlohmann::json clouds = nlohmann::json::object();  // assets::CanonicalCloudConfig
  nlohmann::json sim = nlohmann::json::object();
  nlohmann::json learner = nlohmann::json::object();
  nlohmann::json raw;  // the whole validated document, stored in checkpoints
};

absl::Status ApplyOverride(nlohmann::json& doc, const std::string& assignment);
absl::StatusOr<RunConfig> RunConfigFromJson(const nlohmann::json& doc);
absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path);

}  // namespace e2eaff::server
