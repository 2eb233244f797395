// e2eaffctl eval: evaluate a checkpoint (method.md §10) on the workers and print
// per-object success, AR and MP (docs/EVALUATION.md).
//
// Local (default): starts e2eaff-server in evaluation mode with --workers
// local sim_workers, calls Admin.Evaluate, shuts it down. --server ADDR asks
// a running server's Admin.Evaluate instead.
#include <filesystem>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "cli/command.h"
#include "cli/local_runs.h"

namespace e2eaff::cli {

namespace fs = std::filesystem;

namespace {

struct EvalFlags {
  std::string checkpoint, policy, task, split = "test", config, run_dir, out, server, token_file, tls_ca;
  std::string record_episodes;
  int rounds = 16, replicas = 8, workers = 2, record_limit = 16;
  uint64_t seed = 0;
  bool json = false;
  double timeout_s = 3600;
  std::vector<std::string> overrides;
};

int RunEval(const EvalFlags& f) {
  if (f.checkpoint.empty() == f.policy.empty()) {
    std::cerr << "e2eaffctl eval: give --checkpoint C (or, for tests, --policy zero)\n";
    return kExitUsage;
  }
  if (!f.server.empty() && !f.record_episodes.empty()) {
    std::cerr << "e2eaffctl eval: --record-episodes records on the local workers; it does not apply with --server\n";
    return kExitUsage;
  }
  absl::StatusOr<server::EvalResult> result;
  if (!f.server.empty()) {
    RemoteOptions r;
    r.address = f.server;
    r.token_file = f.token_file;
    r.tls_ca = f.tls_ca;
    r.timeout_s = f.timeout_s;
    result = EvaluateRemote(r, f.checkpoint.empty() ? "policy:" + f.policy : f.checkpoint, f.split, f.rounds,
                            f.replicas);
  } else {
    LocalEvalOptions o;
    o.checkpoint = f.checkpoint;
    o.policy = f.policy;
    o.config = f.config;
    o.run_dir = f.run_dir.empty() ? (fs::temp_directory_path() / absl::StrCat("e2eaff-eval-", getpid())).string()
                                  : f.run_dir;
    if (o.config.empty() && !f.checkpoint.empty()) {
      auto embedded = ExtractEmbeddedRunFiles(f.checkpoint, (fs::path(o.run_dir) / "exported_run").string());
      if (!embedded.ok()) {
        std::cerr << "e2eaffctl eval: " << embedded.status().message() << "\n";
        return kExitUsage;
      }
      // A policy-only export's own copy, else <run dir>/checkpoints/ckpt-N.e2ck -> <run dir>/config.json.
      o.config = !embedded->empty() ? *embedded
                                    : (fs::path(f.checkpoint).parent_path().parent_path() / "config.json").string();
    }
    if (o.config.empty() || !fs::exists(o.config)) {
      std::cerr << "e2eaffctl eval: no run configuration '" << o.config
                << "' (give --config, the training run's config.json)\n";
      return kExitUsage;
    }
    std::ifstream in(o.config);
    nlohmann::json cfg = nlohmann::json::parse(in, nullptr, false);
    if (cfg.is_discarded() || !cfg.is_object()) {
      std::cerr << "e2eaffctl eval: " << o.config << " is not a JSON object\n";
      return kExitUsage;
    }
    const std::string cfg_task = cfg.value("task", std::string("push_drawer"));
    // A multi-task run ("tasks" in its config) is evaluated on the task
    // --task picks (the server checks it is one of them); a single-task
    // run only on its own task.
    const bool multi_task = cfg.contains("tasks");
    if (!f.task.empty() && f.task != cfg_task && !multi_task) {
      std::cerr << "e2eaffctl eval: --task " << f.task << " but " << o.config << " trained " << cfg_task << "\n";
      return kExitUsage;
    }
    const std::string eval_task = f.task.empty() ? cfg_task : f.task;
    o.split = f.split;
    o.rounds = f.rounds;
    o.replicas = f.replicas;
    o.workers = f.workers;
    o.seed = f.seed;
    o.record_episodes = f.record_episodes;
    o.record_limit = f.record_limit;
    auto recorded = RecordedSimOverride(o.config, eval_task, cfg_task);
    if (!recorded.ok()) {
      std::cerr << "e2eaffctl eval: " << recorded.status().message() << "\n";
      return kExitUsage;
    }
    if (recorded->empty()) {
      std::cerr << "[eval] the run recorded no environment spec beside " << o.config
                << ": its sim section is resolved with this build's defaults\n";
    } else {
      o.overrides.push_back(*recorded);  // the training's physics; --set sim.* still applies after it
    }
    if (multi_task) o.overrides.insert(o.overrides.begin(), "task=" + eval_task);
    o.overrides.insert(o.overrides.end(), f.overrides.begin(), f.overrides.end());
    o.timeout_s = f.timeout_s;
    std::cerr << "[eval] " << (f.checkpoint.empty() ? "policy:" + f.policy : f.checkpoint) << " on the " << f.split
              << " split: " << f.rounds << " rounds x " << f.replicas << " replicas, " << f.workers
              << " local workers, task " << eval_task << " (server log " << o.run_dir << "/server.log)\n";
    result = RunLocalEvaluation(o);
  }
  if (!result.ok()) {
    std::cerr << "e2eaffctl eval: " << result.status().message() << "\n";
    return kExitFailure;
  }
  const nlohmann::json j = server::EvalResultToJson(*result);
  if (!f.out.empty()) {
    std::ofstream out(f.out);
    out << j.dump(2) << "\n";
    if (!out) {
      std::cerr << "e2eaffctl eval: cannot write " << f.out << "\n";
      return kExitFailure;
    }
  }
  if (f.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << server::FormatEvalTable(*result);
  }
  return kExitOk;
}

}  // namespace

void RegisterEvalCommand(CLI::App& app, Action* action) {
  static EvalFlags f;
  CLI::App* cmd = app.add_subcommand("eval", "evaluate a checkpoint: per-object success, AR and MP (method.md §10)");
  cmd->add_option("--checkpoint", f.checkpoint,
                  "checkpoint file: ckpt-N.e2ck of a training run, or a policy-only export (export-policy)");
  cmd->add_option("--policy", f.policy, "a scripted policy instead of a checkpoint: zero, or script (the workers' scripted controller, sim.task.warm_start_script; needs --config)");
  cmd->add_option("--task", f.task, "expected task (checked against the run configuration); of a multi-task run: the task to evaluate");
  cmd->add_option("--split", f.split, "train or test")->check(CLI::IsMember({"train", "test"}))->capture_default_str();
  cmd->add_option("--rounds", f.rounds, "rounds of full resets")->check(CLI::Range(1, 1000))->capture_default_str();
  cmd->add_option("--replicas", f.replicas, "replicas per object")->check(CLI::Range(1, 1024))->capture_default_str();
  cmd->add_option("--workers", f.workers, "local sim_workers")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--config", f.config, "run configuration (default: the export's embedded copy, else <run dir>/config.json beside the checkpoint)");
  cmd->add_option("--run-dir", f.run_dir, "directory for the evaluation server's log and outputs");
  cmd->add_option("--seed", f.seed, "evaluation seed (0: from the configuration)");
  cmd->add_option("--set", f.overrides, "override a config value of the evaluation server: path=value");
  cmd->add_option("--out", f.out, "write the result as JSON to this file");
  cmd->add_option("--record-episodes", f.record_episodes,
                  "the local workers write their finished episodes as episode JSON into DIR/local-<i> "
                  "(PNG frames: e2eaff-sim render FILE --out DIR)");
  cmd->add_option("--record-limit", f.record_limit, "most episodes each local worker records")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  cmd->add_flag("--json", f.json, "print JSON instead of the table");
  cmd->add_option("--server", f.server, "ask a running server (HOST:PORT) instead of starting one");
  cmd->add_option("--token-file", f.token_file, "bearer token for --server");
  cmd->add_option("--tls-ca", f.tls_ca, "PEM CA for --server (enables TLS)");
  cmd->add_option("--timeout", f.timeout_s, "deadline in seconds")->capture_default_str();
  cmd->callback([action] { *action = [] { return RunEval(f); }; });
}

}  // namespace e2eaff::cli
