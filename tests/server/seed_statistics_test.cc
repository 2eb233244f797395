// Seed statistics of an experiment cell (server/seed_statistics.h) against
// values computed by hand.
#include <gtest/gtest.h>

#include "server/seed_statistics.h"

namespace e2eaff::server {
namespace {

// One seed's evaluation: object i has successes[i] of `episodes` episodes.
EvalResult Seed(const std::vector<int>& successes, int episodes = 4) {
  EvalResult r;
  for (size_t i = 0; i < successes.size(); ++i) {
    ObjectEvalResult o;
    o.object_id = "o" + std::to_string(i);
    o.episodes = episodes;
    o.successes = successes[i];
    r.objects.push_back(o);
  }
  FinalizeEvalResult(&r);
  return r;
}

TEST(SeedStatistics, MeanAndSpreadOverSeeds) {
  // AR per seed: (1 + 0.5) / 2 = 0.75, (0 + 0.25) / 2 = 0.125, (0.5 + 0.5) / 2 = 0.5.
  const std::vector<EvalResult> seeds = {Seed({4, 2}), Seed({0, 1}), Seed({2, 2})};
  const SeedStats ar = SummarizeSeeds(seeds, CellMetric::kAverageSuccessRate);
  EXPECT_EQ(ar.seeds, 3);
  EXPECT_DOUBLE_EQ(ar.mean, (0.75 + 0.125 + 0.5) / 3);
  EXPECT_DOUBLE_EQ(ar.min, 0.125);
  EXPECT_DOUBLE_EQ(ar.max, 0.75);
  // The interval lies within the range any resample can reach ([0, 1] of
  // the object rates) and holds the mean.
  EXPECT_LE(ar.ci_low, ar.mean);
  EXPECT_GE(ar.ci_high, ar.mean);
  EXPECT_GE(ar.ci_low, 0.0);
  EXPECT_LE(ar.ci_high, 1.0);
  // MP (rate >= 0.5) per seed: 1, 0, 1.
  const SeedStats mp = SummarizeSeeds(seeds, CellMetric::kMasterPercentage);
  EXPECT_DOUBLE_EQ(mp.mean, 2.0 / 3);
  EXPECT_DOUBLE_EQ(mp.min, 0.0);
  EXPECT_DOUBLE_EQ(mp.max, 1.0);
}

TEST(SeedStatistics, BootstrapIntervalOfKnownDistributions) {
  // No variation anywhere: the interval is the point.
  const SeedStats flat = SummarizeSeeds({Seed({2, 2, 2}), Seed({2, 2, 2})}, CellMetric::kAverageSuccessRate);
  EXPECT_DOUBLE_EQ(flat.ci_low, 0.5);
  EXPECT_DOUBLE_EQ(flat.ci_high, 0.5);
  // One seed, objects at rates 0 and 1: a resample's AR is 0, 0.5 or 1 with
  // probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % points are 0 and 1.
  const SeedStats two = SummarizeSeeds({Seed({0, 4})}, CellMetric::kAverageSuccessRate);
  EXPECT_DOUBLE_EQ(two.mean, 0.5);
  EXPECT_DOUBLE_EQ(two.ci_low, 0.0);
  EXPECT_DOUBLE_EQ(two.ci_high, 1.0);
  // 64 such objects: the AR of a resample is Binomial(64, 1/2) / 64, whose
  // 95 % interval is 0.5 -+ 1.96 * sqrt(0.25 / 64) = [0.378, 0.622].
  std::vector<int> many;
  for (int i = 0; i < 64; ++i) many.push_back(i % 2 ? 4 : 0);
  const SeedStats wide = SummarizeSeeds({Seed(many)}, CellMetric::kAverageSuccessRate, 20000);
  EXPECT_NEAR(wide.ci_low, 0.378, 0.02);
  EXPECT_NEAR(wide.ci_high, 0.622, 0.02);
  // Seeds that disagree widen it: two seeds at AR 0 and 1 (no object
  // variation) give resample means 0, 0.5, 1 (1/4, 1/2, 1/4).
  const SeedStats seeds = SummarizeSeeds({Seed({0, 0}), Seed({4, 4})}, CellMetric::kAverageSuccessRate);
  EXPECT_DOUBLE_EQ(seeds.ci_low, 0.0);
  EXPECT_DOUBLE_EQ(seeds.ci_high, 1.0);
}

TEST(SeedStatistics, TheSameOnEveryCallAndEmptyInputIsNoCell) {
  const std::vector<EvalResult> seeds = {Seed({1, 3, 4, 0}), Seed({2, 2, 3, 1})};
  const SeedStats a = SummarizeSeeds(seeds, CellMetric::kAverageSuccessRate);
  const SeedStats b = SummarizeSeeds(seeds, CellMetric::kAverageSuccessRate);
  EXPECT_EQ(a.ci_low, b.ci_low);
  EXPECT_EQ(a.ci_high, b.ci_high);
  EXPECT_EQ(SummarizeSeeds({}, CellMetric::kAverageSuccessRate).seeds, 0);
  EXPECT_EQ(SummarizeSeeds({Seed({})}, CellMetric::kAverageSuccessRate).seeds, 0);
}

}  // namespace
}  // namespace e2eaff::server
