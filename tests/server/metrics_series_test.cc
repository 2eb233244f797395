// The dashboard's curve store (server/metrics_series.h): columns per field,
// missing values, re-logged iterations, thinning, errors, reading a log; and
// a resumed run's metrics.jsonl rewound to its checkpoint (metrics_log.h).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include <gtest/gtest.h>

#include "server/metrics_log.h"
#include "server/metrics_series.h"

namespace e2eaff::server {
namespace {

nlohmann::json Row(int64_t it, double success) {
  return {{"iteration", it}, {"mean_success_train", success}, {"cp_trained", it > 1},
          {"reward_terms_mean", {{"dist", -0.1 * it}, {"q", 0.2}}}, {"schedule", "overlapped"},
          {"diagnostics_by_object", {{"a", {{"grasp", 1}}}}}};
}

TEST(MetricsSeries, ColumnsPerNumericFieldWithMissingValuesAsNull) {
  MetricsSeries s;
  s.Append(Row(1, 0.1));
  nlohmann::json r2 = Row(2, 0.2);
  r2["kl"] = 0.01;  // a field that appears late
  s.Append(r2);
  s.Append(Row(3, 0.3));  // and is missing again
  auto j = s.ToJson(0, {}, 100);
  ASSERT_TRUE(j.ok()) << j.status();
  const auto& ser = (*j)["series"];
  EXPECT_EQ(ser["iteration"], nlohmann::json({1, 2, 3}));
  EXPECT_EQ(ser["kl"], nlohmann::json({nullptr, 0.01, nullptr}));
  EXPECT_EQ(ser["cp_trained"], nlohmann::json({0.0, 1.0, 1.0}));
  EXPECT_DOUBLE_EQ(ser["reward_terms_mean.dist"][2].get<double>(), -0.3);
  EXPECT_FALSE(ser.contains("schedule"));                       // strings are not curves
  EXPECT_FALSE(ser.contains("diagnostics_by_object.a"));         // nor deeper objects
  EXPECT_EQ((*j)["last_iteration"], 3);
}

TEST(MetricsSeries, AReloggedIterationReplacesTheRowsFromIt) {
  MetricsSeries s;
  for (int i = 1; i <= 5; ++i) s.Append(Row(i, 0.1 * i));
  s.Append(Row(4, 0.9));  // a resumed run from a checkpoint of iteration 3
  auto j = s.ToJson(0, {"mean_success_train"}, 100);
  ASSERT_TRUE(j.ok());
  EXPECT_EQ((*j)["series"]["iteration"], nlohmann::json({1, 2, 3, 4}));
  EXPECT_DOUBLE_EQ((*j)["series"]["mean_success_train"][3].get<double>(), 0.9);
}

TEST(MetricsSeries, FromThinningAndUnknownFields) {
  MetricsSeries s;
  for (int i = 1; i <= 1000; ++i) s.Append(Row(i, i / 1000.0));
  auto tail = s.ToJson(990, {"mean_success_train"}, 100);
  ASSERT_TRUE(tail.ok());
  EXPECT_EQ((*tail)["series"]["iteration"].size(), 11u);
  auto thin = s.ToJson(0, {"mean_success_train"}, 10);
  ASSERT_TRUE(thin.ok());
  const auto& its = (*thin)["series"]["iteration"];
  EXPECT_LE(its.size(), 11u);
  EXPECT_EQ(its.front(), 1);
  EXPECT_EQ(its.back(), 1000);  // the newest row is always there
  auto bad = s.ToJson(0, {"mean_success_train", "nope"}, 10);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("nope"), std::string::npos);
  auto none = s.ToJson(5000, {}, 10);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ((*none)["rows"], 0);
}

TEST(MetricsSeries, BoundedMemoryKeepsTheNewestRows) {
  MetricsSeries s(64);
  for (int i = 1; i <= 1000; ++i) s.Append(Row(i, 0.5));
  EXPECT_LE(s.rows(), 64u);
  auto j = s.ToJson(0, {"mean_success_train"}, 1000);
  ASSERT_TRUE(j.ok());
  const auto& its = (*j)["series"]["iteration"];
  EXPECT_EQ(its.back(), 1000);
  for (size_t i = 1; i < its.size(); ++i) EXPECT_LT(its[i - 1].get<int>(), its[i].get<int>());
}

TEST(MetricsSeries, LoadJsonlSkipsAPartialLastLine) {
  const std::string path = ::testing::TempDir() + "/metrics_series_test.jsonl";
  {
    std::ofstream out(path);
    out << Row(1, 0.1).dump() << "\n" << Row(2, 0.2).dump() << "\n" << "{\"no_iteration\": 1}\n"
        << Row(3, 0.3).dump().substr(0, 20);  // what a crash mid-write leaves
  }
  MetricsSeries s;
  auto skipped = s.LoadJsonl(path);
  ASSERT_TRUE(skipped.ok()) << skipped.status();
  EXPECT_EQ(*skipped, 2);
  EXPECT_EQ(s.rows(), 2u);
  EXPECT_FALSE(s.LoadJsonl(path + ".missing").ok());
  std::remove(path.c_str());
}

TEST(MetricsLog, RewindDropsRowsAfterTheCheckpointAndAPartialLine) {
  const std::string path = testing::TempDir() + "/rewind-metrics.jsonl";
  {
    std::ofstream out(path, std::ios::trunc);
    for (int it = 1; it <= 5; ++it) out << Row(it, 0.1 * it).dump() << "\n";
    out << "{\"iteration\": 6, \"mean_succ";  // the stop cut this line
  }
  auto removed = RewindMetricsFile(path, 3);
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(*removed, 3);  // iterations 4 and 5, and the partial line
  std::ifstream in(path);
  std::string line;
  std::vector<int64_t> its;
  while (std::getline(in, line)) its.push_back(nlohmann::json::parse(line)["iteration"].get<int64_t>());
  EXPECT_EQ(its, (std::vector<int64_t>{1, 2, 3}));
  // Nothing after the checkpoint: the file is left as it is.
  auto again = RewindMetricsFile(path, 3);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, 0);
  auto missing = RewindMetricsFile(path + ".none", 3);
  ASSERT_TRUE(missing.ok());
  EXPECT_EQ(*missing, 0);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace e2eaff::server
