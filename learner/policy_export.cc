#include "learner/policy_export.h"

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "learner/config.h"
#include "learner/networks.h"

namespace e2eaff::learner {

absl::StatusOr<ExportSummary> ExportPolicy(const std::string& checkpoint, const std::string& out,
                                           const Sections& extra, ExportWeights weights) {
  auto sec = ReadCheckpointFile(checkpoint);
  if (!sec.ok()) return sec.status();
  for (const char* k : {"config", "meta", "torch"}) {
    if (!sec->count(k)) return absl::DataLossError(absl::StrCat(checkpoint, ": missing section \"", k, "\""));
    if (extra.count(k)) return absl::InvalidArgumentError(absl::StrCat("extra section \"", k, "\" is the export's own"));
  }
  const nlohmann::json cfg_json = nlohmann::json::parse(sec->at("config"), nullptr, false);
  nlohmann::json meta = nlohmann::json::parse(sec->at("meta"), nullptr, false);
  if (cfg_json.is_discarded() || !meta.is_object()) return absl::DataLossError(absl::StrCat(checkpoint, ": bad JSON section"));
  auto cfg = LearnerConfig::FromJson(cfg_json);
  if (!cfg.ok()) {
    return absl::DataLossError(absl::StrCat(checkpoint, ": its configuration does not parse: ", cfg.status().message()));
  }
  ExportSummary summary;
  try {
    // The networks are rebuilt from the configuration and loaded, so a file
    // whose weights do not match it fails here rather than at evaluation.
    // The point count only sizes FLOP estimates; parameters do not depend on it.
    ContactPredictor cp(cfg->contact_predictor);
    ActorCritic ac(cfg->actor_critic, cfg->observation.object_points, cfg->PolicyStateDim());
    torch::serialize::InputArchive in;
    const std::string& tb = sec->at("torch");
    in.load_from(tb.data(), tb.size(), torch::Device(torch::kCPU));
    torch::serialize::InputArchive a_cp, a_ac;
    in.read("cp", a_cp);
    if (weights == ExportWeights::kAverage) {
      if (meta.value("policy_only", false)) {
        return absl::FailedPreconditionError(absl::StrCat(
            checkpoint, ": a policy-only export holds one policy; export the average from the training checkpoint"));
      }
      if (!in.try_read(kEvalAverageArchive, a_ac)) {
        return absl::FailedPreconditionError(
            absl::StrCat(checkpoint, ": no averaged policy in this checkpoint (the run had learner.ppo.eval_weight_ema ",
                         cfg->ppo.eval_weight_ema, "; with it > 0 the average is kept from the first update on)"));
      }
    } else {
      in.read("ac", a_ac);
    }
    cp->load(a_cp);
    ac->load(a_ac);
    torch::serialize::OutputArchive o, o_cp, o_ac;
    cp->save(o_cp);
    ac->save(o_ac);
    o.write("cp", o_cp);
    o.write("ac", o_ac);
    std::ostringstream ts;
    o.save_to(ts);
    Sections exported = extra;
    exported["config"] = sec->at("config");
    exported["torch"] = ts.str();
    for (const char* k : {"rng", "learn_rng"}) meta.erase(k);
    meta["policy_only"] = true;
    if (weights == ExportWeights::kAverage) {
      meta["policy_weights"] = "average";
      meta["policy_weight_ema"] = cfg->ppo.eval_weight_ema;
    }
    meta["exported_from"] = std::filesystem::path(checkpoint).filename().string();
    exported["meta"] = meta.dump();
    summary.iteration = meta.value("iteration", int64_t{0});
    summary.env_steps = meta.value("env_steps", int64_t{0});
    if (absl::Status st = WriteCheckpointFile(out, exported); !st.ok()) return st;
  } catch (const std::exception& e) {
    return absl::DataLossError(absl::StrCat(checkpoint, ": networks do not load: ", e.what()));
  }
  std::error_code ec;
  summary.bytes = std::filesystem::file_size(out, ec);
  return summary;
}

}  // namespace e2eaff::learner
