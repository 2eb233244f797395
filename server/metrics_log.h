// Per-iteration metrics of a training run: one JSON object per line appended
// to <run_dir>/metrics.jsonl (machine-readable, read by `e2eaffctl plot`),
// and a one-line human progress summary on stderr.
//
// Contract: Append() writes and flushes a whole line, so a crash leaves at most
// one partial line at the end, which readers skip. Not thread-safe: the
// training loop is the only writer.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace e2eaff::server {

class MetricsLog {
 public:
  MetricsLog() = default;
  ~MetricsLog();
  MetricsLog(const MetricsLog&) = delete;
  MetricsLog& operator=(const MetricsLog&) = delete;

  absl::Status Open(const std::string& path);
  absl::Status Append(const nlohmann::json& row);

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
};

// A resumed run's metrics.jsonl rewound to its checkpoint: rows of
// iterations after `last_iteration` (written before a stop that came ahead
// of their checkpoint, and about to be trained again) and a partial last
// line are removed, by writing the kept lines to a temporary beside it and
// renaming it over. Returns the number of rows removed (0: the file is left
// untouched); a missing file is 0.
absl::StatusOr<int> RewindMetricsFile(const std::string& path, int64_t last_iteration);

// "it 12 | steps 67.6k | 812 steps/s | success 0.31 | reward -0.4 | cp loss 0.0123 | buffer 37% |
//  workers 2 | episodes 32 (41% reached) | near 90% grasp 12% moved 40%"
// (the diagnostics part only when the row has server/episode_diagnostics.h's
// fields)
std::string FormatProgressLine(const nlohmann::json& row);

// Success of the training episodes over the first and the most recent
// `window` episodes this process saw, from the rows' `episodes`,
// `episode_success_final` (criterion held at the last step, what the success
// EMA tracks) and `episode_success_any` (held at some step, method.md §10's
// evaluation criterion). Counts whole iterations, so a window may hold
// slightly more than `window` episodes.
class EpisodeWindows {
 public:
  struct Rates {
    int64_t episodes = 0;
    double final_step = 0, any_step = 0;
  };
  explicit EpisodeWindows(int window) : window_(window < 1 ? 1 : window) {}
  void Add(const nlohmann::json& row);
  bool empty() const { return first_.n == 0; }
  Rates first() const { return first_.ToRates(); }
  Rates last() const;

 private:
  struct Counts {
    double n = 0, final_hits = 0, any_hits = 0;
    Rates ToRates() const;
  };
  int window_;
  Counts first_;
  std::vector<Counts> recent_;  // per iteration, newest last
};

}  // namespace e2eaff::server
