// The e2eaff-server process: configuration, catalogue and clouds, the
// learner, the gRPC services, local workers, the training loop, checkpoints.
//
// Contract: RunServer returns the process exit code (0 after a clean stop,
// 2 for bad configuration or input, 1 for other failures) and prints every
// error with what was wrong. SIGTERM / SIGINT / Admin.Shutdown stop training
// at the next safe point, write a checkpoint and exit 0;
// Admin.Shutdown(checkpoint: false) stops without writing any (neither the
// final one nor a periodic one of the iteration it interrupts). In
// evaluation and serve-only mode nothing is trained or checkpointed.
// grpc.health.v1 answers "" and each service by full name: all SERVING while
// running, e2eaff.v1.Learner NOT_SERVING in serve-only mode (not
// registered), everything NOT_SERVING once the server is stopping.
#pragma once

#include <string>
#include <vector>

namespace e2eaff::server {

struct ServerFlags {
  std::string config_path;
  std::string run_dir = "runs/default";
  std::string listen;  // overrides server.listen when set
  // The HTTP front (server/http_dashboard.h): dashboard, JSON API, /metrics.
  // Empty: off. "HOST:PORT", ":PORT" or "PORT" (127.0.0.1 without a host).
  std::string http_listen;
  std::string token_file;
  std::string tls_cert, tls_key;
  int spawn_workers = 0;
  // Spawned workers record their finished episodes (sim_worker
  // --record-episodes) into <dir>/local-<i>, at most record_limit each.
  std::string record_episodes;
  int record_limit = 16;
  std::string serve_checkpoint;  // serve-only mode
  // Verify mode (--verify-checkpoint): load serve_checkpoint whole, as a
  // resume would (Trainer::Load, optimiser and buffers included), print its
  // state as one JSON line on stdout and exit 0; exit 2 naming the problem.
  bool verify_only = false;
  // Evaluation mode (docs/EVALUATION.md): evaluate a checkpoint's
  // deterministic policy (or a scripted one: "zero") on a split with the
  // workers, answer Admin.Evaluate, write <run dir>/eval_<split>.json and
  // maps_<split>.json; stay up until Shutdown unless eval_exit.
  std::string evaluate_checkpoint;
  std::string evaluate_policy;  // scripted policy instead of a checkpoint
  std::string eval_split = "test";
  int eval_rounds = 16;
  int eval_replicas = 8;
  uint64_t eval_seed = 0;  // 0: derived from the config's seed
  bool eval_exit = false;
  std::vector<std::string> overrides;  // "path=value"
  // Export mode: write the policy-only export of export_checkpoint to
  // export_out (config_path: the run's config.json, default beside
  // checkpoints/) and exit; see RunPolicyExport.
  std::string export_checkpoint;
  std::string export_out;
  std::string export_weights = "latest";  // "latest" | "average" (learner::ExportWeights)
  std::string worker_binary;  // default: sim_worker beside this executable
  std::string self_path;      // argv[0]
};

int RunServer(const ServerFlags& flags);
// --export-policy: learner/policy_export.h with the run's config.json and
// env_config*.json embedded. Exit 0, or 2 with a message naming the problem.
int RunPolicyExport(const ServerFlags& flags);

}  // namespace e2eaff::server
