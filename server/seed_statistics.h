// Statistics of one experiment cell (a method on a task and split) over its
// seeds, for the tables of `e2eaffctl experiment` (issue 16).
//
// Contract: SummarizeSeeds takes one finalised EvalResult per seed (each
// with its per-object success rates) and returns, for AR or MP (fractions
// in [0, 1]):
//  - mean, min and max of the per-seed values (the spread over seeds);
//  - a 95 % percentile interval of a two-level bootstrap: each resample
//    draws the seeds with replacement, then each drawn seed's objects with
//    replacement, and takes the mean over the drawn seeds of the metric on
//    the drawn objects. It covers both sources of variation the paper's
//    protocol has (training seed, object sample).
// The resampling uses its own generator (std::mt19937_64 seeded by
// `rng_seed`, indices by modulo), so a table is the same on every machine.
// An empty input, or a seed without objects, gives seeds = 0. Pure.
#pragma once

#include <cstdint>
#include <vector>

#include "server/eval_metrics.h"

namespace e2eaff::server {

enum class CellMetric { kAverageSuccessRate, kMasterPercentage };

struct SeedStats {
  int seeds = 0;
  double mean = 0, min = 0, max = 0;
  double ci_low = 0, ci_high = 0;  // 95 % two-level bootstrap interval
  int resamples = 0;
};

SeedStats SummarizeSeeds(const std::vector<EvalResult>& per_seed, CellMetric metric, int resamples = 4000,
                         uint64_t rng_seed = 1);

}  // namespace e2eaff::server
