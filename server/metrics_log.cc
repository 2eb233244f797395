#include "server/metrics_log.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace e2eaff::server {

MetricsLog::~MetricsLog() {
  if (file_ != nullptr) std::fclose(file_);
}

absl::Status MetricsLog::Open(const std::string& path) {
  file_ = std::fopen(path.c_str(), "a");
  if (file_ == nullptr) {
    return absl::PermissionDeniedError(absl::StrCat("cannot open metrics file '", path, "'"));
  }
  path_ = path;
  return absl::OkStatus();
}

absl::Status MetricsLog::Append(const nlohmann::json& row) {
  if (file_ == nullptr) return absl::FailedPreconditionError("metrics log is not open");
  std::string line = row.dump() + "\n";
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0) {
    return absl::DataLossError(absl::StrCat("cannot write metrics file '", path_, "'"));
  }
  return absl::OkStatus();
}

namespace {
double Num(const nlohmann::json& row, const char* key) {
  auto it = row.find(key);
  return (it != row.end() && it->is_number()) ? it->get<double>() : 0.0;
}
std::string Compact(double v) {
  if (v >= 1e6) return absl::StrFormat("%.2fM", v / 1e6);
  if (v >= 1e3) return absl::StrFormat("%.1fk", v / 1e3);
  return absl::StrFormat("%.0f", v);
}
}  // namespace

std::string FormatProgressLine(const nlohmann::json& row) {
  return absl::StrFormat(
      "it %d | steps %s | %.0f steps/s | success %.3f | reward %.3f | cp loss %.4g | "
      "buffer %.0f%% | workers %d",
      static_cast<int>(Num(row, "iteration")), Compact(Num(row, "env_steps")),
      Num(row, "env_steps_per_s"), Num(row, "mean_success_train"), Num(row, "mean_reward"),
      Num(row, "cp_loss"), 100.0 * Num(row, "buffer_fill"), static_cast<int>(Num(row, "workers")));
}

}  // namespace e2eaff::server
