#include "server/metrics_series.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace e2eaff::server {
namespace {

constexpr double kMissing = std::numeric_limits<double>::quiet_NaN();

bool NumberOf(const nlohmann::json& v, double* out) {
  if (v.is_number()) {
    *out = v.get<double>();
    return true;
  }
  if (v.is_boolean()) {
    *out = v.get<bool>() ? 1.0 : 0.0;
    return true;
  }
  return false;
}

// The row's numeric fields, nested objects of numbers flattened one level.
std::map<std::string, double> ScalarFields(const nlohmann::json& row) {
  std::map<std::string, double> out;
  for (auto it = row.begin(); it != row.end(); ++it) {
    if (it.key() == "iteration") continue;
    double v = 0;
    if (NumberOf(it.value(), &v)) {
      out[it.key()] = v;
    } else if (it.value().is_object()) {
      for (auto jt = it.value().begin(); jt != it.value().end(); ++jt) {
        if (NumberOf(jt.value(), &v)) out[it.key() + "." + jt.key()] = v;
      }
    }
  }
  return out;
}

nlohmann::json ValueJson(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

void MetricsSeries::Append(const nlohmann::json& row) {
  std::lock_guard<std::mutex> lock(mu_);
  AppendLocked(row);
}

void MetricsSeries::AppendLocked(const nlohmann::json& row) {
  if (!row.is_object() || !row.contains("iteration") || !row["iteration"].is_number_integer()) return;
  const int64_t it = row["iteration"].get<int64_t>();
  if (!iterations_.empty() && it <= iterations_.back()) TruncateFromLocked(it);
  const size_t n = iterations_.size();
  for (const auto& [name, v] : ScalarFields(row)) {
    auto& col = columns_[name];
    col.resize(n, kMissing);  // a field new in this row: missing before it
    col.push_back(v);
  }
  iterations_.push_back(it);
  for (auto& [name, col] : columns_) col.resize(n + 1, kMissing);  // absent from this row
  last_row_ = row;
  if (iterations_.size() > max_rows_) ThinLocked();
}

void MetricsSeries::TruncateFromLocked(int64_t iteration) {
  const size_t keep = static_cast<size_t>(
      std::lower_bound(iterations_.begin(), iterations_.end(), iteration) - iterations_.begin());
  iterations_.resize(keep);
  for (auto& [name, col] : columns_) col.resize(keep);
}

void MetricsSeries::ThinLocked() {
  // Every second row of the older half goes; the newer half stays whole.
  const size_t half = iterations_.size() / 2;
  std::vector<size_t> keep;
  for (size_t i = 0; i < iterations_.size(); ++i)
    if (i >= half || i % 2 == 0) keep.push_back(i);
  auto take = [&](auto& v) {
    for (size_t k = 0; k < keep.size(); ++k) v[k] = v[keep[k]];
    v.resize(keep.size());
  };
  take(iterations_);
  for (auto& [name, col] : columns_) take(col);
}

absl::StatusOr<int> MetricsSeries::LoadJsonl(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read metrics file '", path, "'"));
  int skipped = 0;
  std::string line;
  std::lock_guard<std::mutex> lock(mu_);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    nlohmann::json row = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (row.is_discarded() || !row.is_object() || !row.contains("iteration") ||
        !row["iteration"].is_number_integer()) {
      ++skipped;
      continue;
    }
    AppendLocked(row);
  }
  return skipped;
}

absl::StatusOr<nlohmann::json> MetricsSeries::ToJson(int64_t from_iteration, const std::vector<std::string>& fields,
                                                     size_t max_points) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> names = fields;
  if (names.empty()) {
    for (const auto& [name, col] : columns_) names.push_back(name);
  } else {
    std::vector<std::string> unknown;
    for (const auto& f : names)
      if (columns_.count(f) == 0) unknown.push_back(f);
    if (!unknown.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "fields: unknown ", absl::StrJoin(unknown, ", "), " (GET /api/curves/fields lists the ",
          columns_.size(), " known)"));
    }
  }
  const size_t first = static_cast<size_t>(
      std::lower_bound(iterations_.begin(), iterations_.end(), from_iteration) - iterations_.begin());
  const size_t count = iterations_.size() - first;
  const size_t cap = std::max<size_t>(max_points, 2);
  const size_t stride = count > cap ? (count + cap - 1) / cap : 1;
  std::vector<size_t> rows;
  for (size_t i = first; i < iterations_.size(); i += stride) rows.push_back(i);
  if (count > 0 && rows.back() != iterations_.size() - 1) rows.push_back(iterations_.size() - 1);

  nlohmann::json series = nlohmann::json::object();
  nlohmann::json its = nlohmann::json::array();
  for (size_t r : rows) its.push_back(iterations_[r]);
  series["iteration"] = std::move(its);
  for (const auto& name : names) {
    const auto& col = columns_.at(name);
    nlohmann::json vals = nlohmann::json::array();
    for (size_t r : rows) vals.push_back(ValueJson(col[r]));
    series[name] = std::move(vals);
  }
  nlohmann::json out;
  out["rows"] = rows.size();
  out["last_iteration"] = iterations_.empty() ? nlohmann::json(nullptr) : nlohmann::json(iterations_.back());
  out["fields"] = names;
  out["series"] = std::move(series);
  return out;
}

std::vector<std::string> MetricsSeries::FieldNames() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> names;
  for (const auto& [name, col] : columns_) names.push_back(name);
  return names;
}

size_t MetricsSeries::rows() const {
  std::lock_guard<std::mutex> lock(mu_);
  return iterations_.size();
}

nlohmann::json MetricsSeries::LastRow() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_row_;
}

}  // namespace e2eaff::server
