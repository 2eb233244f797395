// e2eaff-server: the learner server. See server/server_app.h and README.md.
#include <CLI/CLI.hpp>

#include "e2eaff/version.h"
#include "platform/mutex_checks.h"
#include "platform/openblas_core.h"
#include "rpc/stop_signals.h"
#include "server/server_app.h"

int main(int argc, char** argv) {
  // First: it may re-execute the program so OpenBLAS loads with a kernel
  // family this CPU runs (platform/openblas_core.h).
  e2eaff::platform::EnsureOpenblasCoretype(argv);
  e2eaff::platform::ConfigureAbslDeadlockDetection();  // platform/mutex_checks.h
  e2eaff::rpc::InstallStopSignalHandlers();  // before anything starts threads
  CLI::App app{"e2eaff learner server: trains the contact predictor and the policy, serves affordance maps"};
  e2eaff::server::ServerFlags f;
  f.self_path = argv[0];
  app.add_option("--config", f.config_path, "run configuration (JSON, see configs/)");
  app.add_option("--run-dir", f.run_dir, "run directory: checkpoints, metrics, logs")->capture_default_str();
  app.add_option("--listen", f.listen, "listen address (default from config: 127.0.0.1:50051)");
  app.add_option("--http", f.http_listen,
                 "serve the dashboard, its JSON API and /metrics over HTTP on HOST:PORT, :PORT or PORT "
                 "(127.0.0.1 without a host; off by default; the --token-file token guards it; docs/DASHBOARD.md)");
  app.add_option("--token-file", f.token_file, "bearer token required for Learner and Admin calls");
  app.add_option("--tls-cert", f.tls_cert, "PEM certificate chain (enables TLS)");
  app.add_option("--tls-key", f.tls_key, "PEM private key");
  app.add_option("--spawn-workers", f.spawn_workers, "launch and supervise N local sim_worker processes")
      ->check(CLI::Range(0, 64));
  app.add_option("--worker-binary", f.worker_binary, "sim_worker executable for --spawn-workers");
  app.add_option("--record-episodes", f.record_episodes,
                 "spawned workers write their finished episodes as episode JSON into DIR/local-<i> "
                 "(render: e2eaff-sim render)");
  app.add_option("--record-limit", f.record_limit, "most episodes each spawned worker records")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--serve", f.serve_checkpoint, "serve affordance queries from CHECKPOINT, no training");
  std::string verify;
  app.add_option("--verify-checkpoint", verify,
                 "load CHECKPOINT whole as a resume would and print its iteration, env steps and per-object "
                 "success rates and contact-buffer fill as one JSON line; exit 0, or 2 naming the problem")
      ->excludes("--serve");
  app.add_option("--evaluate", f.evaluate_checkpoint,
                 "evaluation mode: evaluate CHECKPOINT's deterministic policy on the workers (docs/EVALUATION.md)");
  app.add_option("--evaluate-policy", f.evaluate_policy, "evaluation mode with a scripted policy instead: zero, or script (the workers' sim.task.warm_start_script)");
  app.add_option("--split", f.eval_split, "evaluation split: train or test")->capture_default_str();
  app.add_option("--rounds", f.eval_rounds, "evaluation rounds of full resets")->capture_default_str();
  app.add_option("--replicas", f.eval_replicas, "evaluation replicas per object")->capture_default_str();
  app.add_option("--eval-seed", f.eval_seed, "evaluation seed (0: from the config's seed)");
  app.add_flag("--exit-after-eval", f.eval_exit, "exit when the evaluation finished instead of waiting for Shutdown");
  app.add_option("--export-policy", f.export_checkpoint,
                 "write a policy-only export of CHECKPOINT (networks + the run's configuration) to --out and exit");
  app.add_option("--out", f.export_out, "output file of --export-policy");
  app.add_option("--weights", f.export_weights,
                 "--export-policy's actor-critic: latest (the policy that acted) or average (the running average "
                 "kept with learner.ppo.eval_weight_ema > 0)")
      ->check(CLI::IsMember({"latest", "average"}))
      ->capture_default_str();
  app.add_option("--set", f.overrides, "override a config value: path=value (repeatable)");
  app.set_version_flag("--version", std::string("e2eaff-server ") + E2EAFF_VERSION + "\n" +
                                        e2eaff::platform::OpenblasCoreReport());
  CLI11_PARSE(app, argc, argv);
  if (!verify.empty()) {
    f.serve_checkpoint = verify;
    f.verify_only = true;
  }
  if (!f.export_checkpoint.empty()) return e2eaff::server::RunPolicyExport(f);
  return e2eaff::server::RunServer(f);
}
