#include "server/metrics_log.h"

#include <filesystem>
#include <fstream>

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

absl::StatusOr<int> RewindMetricsFile(const std::string& path, int64_t last_iteration) {
  std::ifstream in(path);
  if (!in) return 0;
  std::string kept, line;
  int removed = 0;
  while (std::getline(in, line)) {
    const nlohmann::json row = nlohmann::json::parse(line, nullptr, false);
    if (row.is_discarded() || !row.is_object()) {  // a partial line: readers skip it, and it is never completed
      ++removed;
      continue;
    }
    auto it = row.find("iteration");
    if (it != row.end() && it->is_number_integer() && it->get<int64_t>() > last_iteration) {
      ++removed;
      continue;
    }
    kept += line + "\n";
  }
  in.close();
  if (removed == 0) return 0;
  const std::string tmp = path + ".rewind";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << kept;
    if (!out.flush()) return absl::DataLossError(absl::StrCat("cannot write '", tmp, "'"));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return absl::DataLossError(absl::StrCat("cannot replace '", path, "': ", ec.message()));
  return removed;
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
  // Episodes that ended this iteration: share successful at any step.
  std::string episodes;
  if (Num(row, "episodes") > 0) {
    episodes = absl::StrFormat(" | episodes %d (%.0f%% reached)", static_cast<int>(Num(row, "episodes")),
                               100.0 * Num(row, "episode_success_any"));
    // Where failing episodes stop: reaching, grasping or moving the part.
    if (row.contains("episode_near_handle")) {
      absl::StrAppendFormat(&episodes, " | near %.0f%% grasp %.0f%% moved %.0f%%",
                            100.0 * Num(row, "episode_near_handle"), 100.0 * Num(row, "episode_grasp"),
                            100.0 * Num(row, "episode_moved"));
    }
  }
  // Episodes begun from a demonstration state (env.reset.demo_start_share):
  // share still successful at their final step.
  if (Num(row, "demo_episodes") > 0) {
    absl::StrAppendFormat(&episodes, " | demo starts %d (%.0f%% held)", static_cast<int>(Num(row, "demo_episodes")),
                          100.0 * Num(row, "demo_episode_success_final"));
  }
  // The scripted warm start: the workers' scripts acted, the actor cloned them.
  if (Num(row, "scripted_samples") > 0) {
    absl::StrAppendFormat(&episodes, " | scripted warm start (bc loss %.3g)", Num(row, "bc_loss"));
  } else if (Num(row, "labelled_samples") > 0) {
    absl::StrAppendFormat(&episodes, " | bc aux loss %.3g", Num(row, "bc_aux_loss"));
  }
  return absl::StrFormat(
      "it %d | steps %s | %.0f steps/s | success %.3f | reward %.3f | cp loss %.4g | "
      "buffer %.0f%% | workers %d",
      static_cast<int>(Num(row, "iteration")), Compact(Num(row, "env_steps")),
      Num(row, "env_steps_per_s"), Num(row, "mean_success_train"), Num(row, "mean_reward"),
      Num(row, "cp_loss"), 100.0 * Num(row, "buffer_fill"), static_cast<int>(Num(row, "workers"))) +
         episodes;
}

EpisodeWindows::Rates EpisodeWindows::Counts::ToRates() const {
  Rates r;
  r.episodes = static_cast<int64_t>(n);
  if (n > 0) {
    r.final_step = final_hits / n;
    r.any_step = any_hits / n;
  }
  return r;
}

void EpisodeWindows::Add(const nlohmann::json& row) {
  Counts c;
  c.n = Num(row, "episodes");
  if (c.n <= 0) return;
  c.final_hits = c.n * Num(row, "episode_success_final");
  c.any_hits = c.n * Num(row, "episode_success_any");
  if (first_.n < window_) {
    first_.n += c.n;
    first_.final_hits += c.final_hits;
    first_.any_hits += c.any_hits;
  }
  recent_.push_back(c);
  // Keep just enough iterations to cover the window.
  double kept = 0;
  size_t keep_from = recent_.size();
  while (keep_from > 0 && kept < window_) kept += recent_[--keep_from].n;
  recent_.erase(recent_.begin(), recent_.begin() + static_cast<std::ptrdiff_t>(keep_from));
}

EpisodeWindows::Rates EpisodeWindows::last() const {
  Counts sum;
  for (const Counts& c : recent_) {
    sum.n += c.n;
    sum.final_hits += c.final_hits;
    sum.any_hits += c.any_hits;
  }
  return sum.ToRates();
}

}  // namespace e2eaff::server
