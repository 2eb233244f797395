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

#include <nlohmann/json.hpp>

#include "absl/status/status.h"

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

// "it 12 | steps 67.6k | 812 steps/s | success 0.31 | cp loss 0.0123 | buffer 37% | workers 2"
std::string FormatProgressLine(const nlohmann::json& row);

}  // namespace e2eaff::server
