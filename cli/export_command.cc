// e2eaffctl export-policy: a policy-only export of a training checkpoint
// (learner/policy_export.h). The work needs LibTorch, which e2eaffctl does
// not link, so this command runs `e2eaff-server --export-policy` in its place.
#include <unistd.h>

#include <iostream>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/local_runs.h"

namespace e2eaff::cli {

namespace {

struct ExportFlags {
  std::string checkpoint, out, config;
  std::string weights = "latest";
};

int RunExport(const ExportFlags& f) {
  std::vector<std::string> argv = {SiblingBinary("server", "e2eaff-server"), "--export-policy", f.checkpoint,
                                   "--out", f.out};
  if (!f.config.empty()) argv.insert(argv.end(), {"--config", f.config});
  argv.insert(argv.end(), {"--weights", f.weights});
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  execvp(args[0], args.data());
  std::cerr << "e2eaffctl export-policy: cannot run " << argv[0] << " (build or install e2eaff-server beside e2eaffctl)\n";
  return kExitFailure;
}

}  // namespace

void RegisterExportCommand(CLI::App& app, Action* action) {
  auto f = std::make_shared<ExportFlags>();
  CLI::App* cmd = app.add_subcommand(
      "export-policy",
      "write a policy-only checkpoint (networks, configuration, catalogue hashes, environment specs; no optimiser "
      "or rollout state) that `eval --checkpoint` and `e2eaff-server --serve` read on their own");
  cmd->add_option("--checkpoint", f->checkpoint, "training checkpoint (RUN/checkpoints/ckpt-N.e2ck)")->required();
  cmd->add_option("--out", f->out, "output file, e.g. results/checkpoints/<task>-<method>-s<seed>.e2ck")->required();
  cmd->add_option("--config", f->config, "the run's config.json (default: RUN/config.json beside checkpoints/)");
  cmd->add_option("--weights", f->weights,
                  "the actor-critic to export: latest (the policy that acted) or average (the running average of a "
                  "run with learner.ppo.eval_weight_ema > 0)")
      ->check(CLI::IsMember({"latest", "average"}))
      ->capture_default_str();
  cmd->callback([f, action] { *action = [f] { return RunExport(*f); }; });
}

}  // namespace e2eaff::cli
