// e2eaff-server --export-policy CHECKPOINT --out FILE: the policy-only export
// of a training checkpoint with the run's configuration and environment specs
// embedded (learner/policy_export.h), so that `e2eaffctl eval --checkpoint
// FILE` and `e2eaff-server --serve FILE` need nothing else from the run.
#include <filesystem>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "learner/checkpoint_file.h"
#include "learner/policy_export.h"
#include "server/run_config.h"
#include "server/server_app.h"

namespace e2eaff::server {

namespace fs = std::filesystem;

namespace {

absl::StatusOr<learner::ExportSummary> Export(const ServerFlags& flags) {
  if (flags.export_out.empty()) return absl::InvalidArgumentError("--export-policy needs --out FILE");
  // RUN/checkpoints/ckpt-N.e2ck -> RUN/config.json, unless --config names it.
  const fs::path config = flags.config_path.empty()
                              ? fs::path(flags.export_checkpoint).parent_path().parent_path() / "config.json"
                              : fs::path(flags.config_path);
  if (!fs::exists(config)) {
    return absl::InvalidArgumentError(absl::StrCat("--export-policy ", flags.export_checkpoint, ": no run configuration ",
                                                   config.string(), " (give the training run's --config RUN/config.json)"));
  }
  auto doc = ReadJsonFile(config.string());
  if (!doc.ok()) return doc.status();
  if (auto parsed = RunConfigFromJson(*doc); !parsed.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(config.string(), ": ", parsed.status().message()));
  }
  learner::Sections extra;
  extra[learner::kRunConfigSection] = doc->dump(2);
  // The environment specs the run recorded beside its configuration
  // (env_config.json, env_config_<task>.json), each checked to be JSON.
  const std::string env = learner::kEnvConfigSection;
  for (const auto& e : fs::directory_iterator(config.parent_path())) {
    const std::string stem = e.path().stem().string();
    if (e.path().extension() != ".json" || (stem != env && stem.rfind(env + "_", 0) != 0)) continue;
    auto spec = ReadJsonFile(e.path().string());
    if (!spec.ok()) return spec.status();
    extra[stem] = spec->dump(2);
  }
  if (!extra.count(env)) {
    std::cerr << "[export] " << config.parent_path().string() << " has no env_config.json: an evaluation of the "
              << "export resolves the sim section with its build's defaults\n";
  }
  if (flags.export_weights != "latest" && flags.export_weights != "average") {
    return absl::InvalidArgumentError(
        absl::StrCat("--weights must be latest or average, got \"", flags.export_weights, "\""));
  }
  return learner::ExportPolicy(flags.export_checkpoint, flags.export_out, extra,
                               flags.export_weights == "average" ? learner::ExportWeights::kAverage
                                                                 : learner::ExportWeights::kLatest);
}

}  // namespace

int RunPolicyExport(const ServerFlags& flags) {
  auto summary = Export(flags);
  if (!summary.ok()) {
    std::cerr << "e2eaff-server: " << summary.status().message() << "\n";
    return 2;
  }
  std::cerr << absl::StrFormat("[export] %s: iteration %d, %d env steps, %.1f MB (networks%s, configuration, "
                               "environment specs; no optimiser or rollout state)\n",
                               flags.export_out, summary->iteration, summary->env_steps, summary->bytes / 1e6,
                               flags.export_weights == "average" ? ", the averaged actor-critic" : "");
  return 0;
}

}  // namespace e2eaff::server
