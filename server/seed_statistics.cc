#include "server/seed_statistics.h"

#include <algorithm>
#include <random>

namespace e2eaff::server {
namespace {

double MetricOf(const std::vector<double>& rates, CellMetric metric, double mp_threshold) {
  if (rates.empty()) return 0.0;
  double sum = 0;
  for (double r : rates) sum += metric == CellMetric::kAverageSuccessRate ? r : (r >= mp_threshold ? 1.0 : 0.0);
  return sum / static_cast<double>(rates.size());
}

// The value at quantile q of sorted values (the lower of the two neighbours).
double Quantile(const std::vector<double>& sorted, double q) {
  const size_t i = static_cast<size_t>(q * static_cast<double>(sorted.size() - 1));
  return sorted[std::min(i, sorted.size() - 1)];
}

}  // namespace

SeedStats SummarizeSeeds(const std::vector<EvalResult>& per_seed, CellMetric metric, int resamples,
                         uint64_t rng_seed) {
  SeedStats s;
  std::vector<std::vector<double>> rates;
  std::vector<double> thresholds, values;
  for (const EvalResult& r : per_seed) {
    if (r.objects.empty()) return SeedStats{};
    std::vector<double> v;
    for (const ObjectEvalResult& o : r.objects) v.push_back(SuccessRate(o.successes, o.episodes));
    values.push_back(MetricOf(v, metric, r.mp_threshold));
    rates.push_back(std::move(v));
    thresholds.push_back(r.mp_threshold);
  }
  if (values.empty()) return s;
  s.seeds = static_cast<int>(values.size());
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(values.size());
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  s.resamples = std::max(1, resamples);
  std::mt19937_64 rng(rng_seed);
  std::vector<double> boot(static_cast<size_t>(s.resamples));
  std::vector<double> drawn;
  for (double& b : boot) {
    double total = 0;
    for (size_t k = 0; k < rates.size(); ++k) {
      const size_t seed = static_cast<size_t>(rng() % rates.size());
      const std::vector<double>& r = rates[seed];
      drawn.clear();
      for (size_t j = 0; j < r.size(); ++j) drawn.push_back(r[static_cast<size_t>(rng() % r.size())]);
      total += MetricOf(drawn, metric, thresholds[seed]);
    }
    b = total / static_cast<double>(rates.size());
  }
  std::sort(boot.begin(), boot.end());
  s.ci_low = Quantile(boot, 0.025);
  s.ci_high = Quantile(boot, 0.975);
  return s;
}

}  // namespace e2eaff::server
