// MetricsSeries: the training curves the dashboard draws, kept in memory as
// one column per numeric field of the metrics rows (server/metrics_log.h).
//
// Contract:
//  - Append(row) takes every top-level field of the row whose value is a
//    number or a boolean (booleans as 0/1), and one level of nested objects
//    of numbers as "parent.child" (reward_terms_mean.dist, ...). Strings,
//    arrays and deeper objects are skipped. A field missing from a row is
//    NaN in that row's place (JSON null in ToJson), so every column has one
//    value per row.
//  - Rows must have an integer "iteration"; a row whose iteration is not
//    above the last one's (a resumed run re-logging an iteration) replaces
//    the rows from that iteration on, so the curve stays monotone.
//  - LoadJsonl(path) appends the rows of an existing metrics.jsonl (a
//    resumed run shows its whole curve); unparsable lines (the one partial
//    line a crash may leave) are skipped and counted.
//  - ToJson(from_iteration, fields, max_points): the rows with iteration >=
//    from_iteration, the named fields (all when empty; unknown names are
//    an INVALID_ARGUMENT naming them), thinned to at most max_points rows by
//    keeping every k-th and always the last. Columnar:
//    {"rows": n, "last_iteration": i, "fields": [...],
//     "series": {"iteration": [...], "<field>": [...]}}.
// Units: those of the rows (seconds, env steps, shares in [0, 1]).
// Thread-safety: all methods are thread-safe (the training loop appends,
// HTTP handlers read).
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace e2eaff::server {

class MetricsSeries {
 public:
  // At most this many rows are kept; beyond it the oldest half is thinned to
  // every second row, so a run of any length stays bounded. A row of the
  // presets' metrics holds about 80 numeric fields, 0.7–1 KB with the
  // columns' spare capacity: 20,000 rows are at most about 20 MB (at
  // 200,000 a 45-minute soak's heap in use grew by this store alone, 2.5 MB
  // in 3,000 iterations, toward 200 MB; docs/RELIABILITY.md).
  explicit MetricsSeries(size_t max_rows = 20000) : max_rows_(max_rows < 16 ? 16 : max_rows) {}

  void Append(const nlohmann::json& row);
  // Returns the number of lines skipped as unparsable or without iteration.
  absl::StatusOr<int> LoadJsonl(const std::string& path);

  absl::StatusOr<nlohmann::json> ToJson(int64_t from_iteration, const std::vector<std::string>& fields,
                                        size_t max_points) const;
  std::vector<std::string> FieldNames() const;
  size_t rows() const;
  // The newest row as appended (null before the first).
  nlohmann::json LastRow() const;

 private:
  void AppendLocked(const nlohmann::json& row);
  void TruncateFromLocked(int64_t iteration);
  void ThinLocked();

  const size_t max_rows_;
  mutable std::mutex mu_;
  std::vector<int64_t> iterations_;
  std::map<std::string, std::vector<double>> columns_;
  nlohmann::json last_row_;
};

}  // namespace e2eaff::server
