// Fuzz target of the run-configuration parser (server/run_config.h).
//
// Input: optional override lines "set PATH=VALUE" (as e2eaff-server --set
// gives them) followed by the JSON text of the configuration. The JSON is
// parsed as ReadJsonFile does; each override goes through ApplyOverride and
// the result through RunConfigFromJson.
// Checks, for every accepted configuration: the task is one of the tasks;
// the validated ranges hold; integer fields equal the document's numbers
// (no silent narrowing); and the stored document (RunConfig::raw, which
// checkpoints keep and serve mode reads back) is accepted again with the
// same task, tasks and fields.
#include <algorithm>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "server/query_options.h"
#include "server/run_config.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

int RunConfigTarget(const uint8_t* data, size_t size) {
  absl::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> overrides;
  while (absl::StartsWith(text, "set ")) {
    const size_t eol = text.find('\n');
    if (eol == absl::string_view::npos) break;
    overrides.emplace_back(text.substr(4, eol - 4));
    text.remove_prefix(eol + 1);
  }
  nlohmann::json doc = nlohmann::json::parse(std::string_view(text.data(), text.size()), nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return 0;
  for (const std::string& o : overrides) {
    if (!server::ApplyOverride(doc, o).ok()) return 0;
  }
  absl::StatusOr<server::RunConfig> c = server::RunConfigFromJson(doc);
  if (!c.ok()) return 0;
  FuzzCheck(!c->tasks.empty(), "accepted config has no task");
  FuzzCheck(std::find(c->tasks.begin(), c->tasks.end(), c->task) != c->tasks.end(), "task is not one of tasks");
  FuzzCheck(c->replicas >= 1 && c->replicas <= 1024, absl::StrCat("replicas = ", c->replicas));
  FuzzCheck(c->envs_per_worker >= 1 && c->envs_per_worker <= 1024,
            absl::StrCat("envs_per_worker = ", c->envs_per_worker));
  FuzzCheck(c->worker_timeout_s > 0, absl::StrCat("worker_timeout_s = ", c->worker_timeout_s));
  FuzzCheck(c->max_query_points >= 16, absl::StrCat("max_query_points = ", c->max_query_points));

  // Integer fields hold the document's value, not a narrowed one.
  auto same = [](const nlohmann::json& section, const char* key, const nlohmann::json& parsed) {
    return !section.is_object() || !section.contains(key) || section.at(key) == parsed;
  };
  const nlohmann::json& srv = doc.contains("server") ? doc.at("server") : nlohmann::json();
  FuzzCheck(same(doc, "replicas", c->replicas) && same(doc, "seed", c->seed) &&
                same(srv, "max_query_points", c->max_query_points) &&
                same(srv, "checkpoint_every", c->checkpoint_every),
            "an integer field differs from the document's value");
  absl::StatusOr<server::QueryBatchOptions> query = server::QueryBatchOptions::FromJson(c->query);
  FuzzCheck(query.ok(), "server.query accepted once, rejected again");
  FuzzCheck(same(c->query, "max_queue", query->max_queue) &&
                same(c->query, "max_batch_requests", query->max_batch_requests),
            "a server.query integer differs from the document's value");

  absl::StatusOr<server::RunConfig> again = server::RunConfigFromJson(c->raw);
  FuzzCheck(again.ok(), absl::StrCat("the stored document is rejected: ", again.status().message()));
  FuzzCheck(again->task == c->task && again->tasks == c->tasks, "the stored document names other tasks");
  FuzzCheck(again->raw == c->raw, "the stored document changes when read back");
  FuzzCheck(again->seed == c->seed && again->replicas == c->replicas && again->listen == c->listen &&
                again->catalogue_seed == c->catalogue_seed && again->max_objects == c->max_objects &&
                again->checkpoint_every == c->checkpoint_every && again->schedule == c->schedule,
            "the stored document reads back to other values");
  // The round trip through text, as config.json in a run directory.
  const nlohmann::json reread = nlohmann::json::parse(c->raw.dump(), nullptr, /*allow_exceptions=*/false);
  FuzzCheck(!reread.is_discarded(), "the stored document's text does not parse");
  FuzzCheck(server::RunConfigFromJson(reread).ok(), "the stored document's text is rejected");
  return 0;
}

}  // namespace e2eaff::fuzz
