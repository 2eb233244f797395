// Policy-only checkpoint exports.
//
// ExportPolicy reads a training checkpoint (Trainer::Save) and writes a file
// of the same container format (checkpoint_file.h) holding only what
// evaluation and serving read (Trainer::LoadPolicy): the learner
// configuration ("config"), the counters, stage, catalogue hashes and object
// ids ("meta", with "policy_only": true and the source's file name), and the
// two networks' parameters and buffers ("torch": "cp" and "ac"; with
// `weights` kAverage the actor-critic is the checkpoint's running average,
// kEvalAverageArchive, and meta records "policy_weights": "average"). Optimiser
// state, rollout storage, contact buffers, maps and RNG states are left out,
// so the file is a few MB instead of tens and cannot resume training
// (Trainer::Load refuses it by name). `extra` sections are stored as given;
// the server stores the run's configuration and environment specs there
// (checkpoint_file.h, EmbeddedRunFiles), so that the file alone can be
// evaluated and served.
// Errors: the source's read errors; DataLoss for a file without the
// sections or with networks that do not match its configuration;
// FailedPrecondition for kAverage from a checkpoint without an average
// (learner.ppo.eval_weight_ema was 0, or no update had run);
// InvalidArgument when `extra` names a section the export writes itself.
// Threading: stateless; uses the default torch thread pool.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "learner/checkpoint_file.h"

namespace e2eaff::learner {

struct ExportSummary {
  int64_t iteration = 0;
  int64_t env_steps = 0;
  uint64_t bytes = 0;  // size of the written file
};

enum class ExportWeights { kLatest, kAverage };

absl::StatusOr<ExportSummary> ExportPolicy(const std::string& checkpoint, const std::string& out,
                                           const Sections& extra, ExportWeights weights = ExportWeights::kLatest);

}  // namespace e2eaff::learner
