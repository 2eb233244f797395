// Running e2eaff-server as a child of e2eaffctl: evaluation runs (Admin.Evaluate
// on a server in evaluation mode with local workers) and training runs, for
// `e2eaffctl eval` and `e2eaffctl experiment`.
//
// Contract: every function returns an error naming what failed and the log
// file to read; a child that outlives its deadline is stopped (SIGTERM, then
// SIGKILL after 10 s). Children stay in e2eaffctl's process group, so Ctrl-C
// stops them too (a training server checkpoints on SIGINT). Local servers
// listen on 127.0.0.1 on a free port. Not thread-safe (one run at a time).
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/eval_metrics.h"

namespace e2eaff::cli {

// An executable of this build / installation: beside e2eaffctl (bin/) or in
// the build tree (build/cli/e2eaffctl -> build/<folder>/<name>).
std::string SiblingBinary(const std::string& folder, const std::string& name);

// The environment spec a training run recorded for `task`
// (<config dir>/env_config.json for the run's task `run_task`, else
// env_config_<task>.json) as a "sim=<json>" server override, so an evaluation
// runs the physics the policy was trained in even under a build with other
// defaults. Empty when the run recorded none (older runs); an error when the
// file is there but unreadable.
absl::StatusOr<std::string> RecordedSimOverride(const std::string& config_path, const std::string& task,
                                                const std::string& run_task);

// A policy-only export's embedded run files (learner/checkpoint_file.h,
// EmbeddedRunFiles) written into `dir` (created); returns the path of the
// written config.json, or "" when the checkpoint embeds none (a training
// checkpoint). An unreadable checkpoint is an error naming it.
absl::StatusOr<std::string> ExtractEmbeddedRunFiles(const std::string& checkpoint, const std::string& dir);

struct LocalEvalOptions {
  std::string server_binary;     // default: SiblingBinary("server", "e2eaff-server")
  std::string config;            // run configuration (the training run's config.json)
  std::string checkpoint;        // or `policy` (scripted: "zero")
  std::string policy;
  std::string split = "test";
  int rounds = 16;
  int replicas = 8;
  int workers = 2;
  uint64_t seed = 0;
  std::vector<std::string> overrides;  // --set path=value for the server
  std::string run_dir;           // server run dir (logs, eval_<split>.json, maps_<split>.json)
  double timeout_s = 3600;
  std::string record_episodes;   // the workers' episode JSON (server --record-episodes)
  int record_limit = 16;
};

// Starts `e2eaff-server --evaluate ... --spawn-workers N`, calls Admin.Evaluate
// (waits for the result), shuts the server down.
absl::StatusOr<server::EvalResult> RunLocalEvaluation(const LocalEvalOptions& options);

struct RemoteOptions {
  std::string address;
  std::string token_file, tls_ca;
  double timeout_s = 3600;
};
// Admin.Evaluate on a running server (an evaluation server answers its result).
absl::StatusOr<server::EvalResult> EvaluateRemote(const RemoteOptions& remote, const std::string& checkpoint,
                                                  const std::string& split, int rounds, int replicas);

struct LocalTrainOptions {
  std::string server_binary;
  std::string config;
  std::vector<std::string> overrides;
  std::string run_dir;
  int workers = 2;
  double timeout_s = 7200;
};
// Runs a training server to its budget (exit 0 expected); its log is
// <run_dir>/server.log. Returns the newest checkpoint's path.
absl::StatusOr<std::string> RunLocalTraining(const LocalTrainOptions& options);

// `e2eaff-server --export-policy CHECKPOINT --out OUT` as a child (its output
// appended to `log`): a policy-only export (learner/policy_export.h).
absl::Status ExportPolicyLocally(const std::string& checkpoint, const std::string& out, const std::string& log);

// The newest ckpt-*.e2ck of dir (NotFound when none).
absl::StatusOr<std::string> NewestCheckpoint(const std::string& dir);

}  // namespace e2eaff::cli
