// The shipped run presets (configs/default.json, configs/train_*.json) parse
// as run configurations and their learner sections as learner
// configurations, so a preset edited by hand fails here, naming the file,
// instead of at the start of a long run.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "server/run_config.h"

namespace e2eaff::server {
namespace {

TEST(RunPresets, EveryShippedPresetParses) {
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  const std::filesystem::path dir = std::filesystem::path(src ? src : ".") / "configs";
  std::vector<std::filesystem::path> presets = {dir / "default.json"};
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("train_", 0) == 0 && e.path().extension() == ".json") presets.push_back(e.path());
  }
  ASSERT_GE(presets.size(), 5u) << "default.json and the four task presets at least";
  for (const auto& p : presets) {
    auto doc = ReadJsonFile(p.string());
    ASSERT_TRUE(doc.ok()) << p << ": " << doc.status();
    auto run = RunConfigFromJson(*doc);
    ASSERT_TRUE(run.ok()) << p << ": " << run.status();
    auto learner = learner::LearnerConfig::FromJson(run->learner);
    EXPECT_TRUE(learner.ok()) << p << ": " << learner.status();
  }
}

// The bc_ppo preset carries the demonstration replay at the weight measured
// in docs/RESULTS.md ("Fifteenth session").
TEST(RunPresets, TheBcPpoPresetKeepsTheReplayWeight) {
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  auto doc = ReadJsonFile(std::string(src ? src : ".") + "/configs/train_pull_drawer_bc_ppo.json");
  ASSERT_TRUE(doc.ok()) << doc.status();
  auto run = RunConfigFromJson(*doc);
  ASSERT_TRUE(run.ok()) << run.status();
  auto learner = learner::LearnerConfig::FromJson(run->learner);
  ASSERT_TRUE(learner.ok()) << learner.status();
  EXPECT_EQ(learner->variant.warm_start_iterations, 300);
  EXPECT_EQ(learner->variant.demo_replay_capacity, 16384);
  EXPECT_FLOAT_EQ(learner->variant.demo_replay_coef, 100.f);
  EXPECT_EQ(learner->variant.demo_replay_batch, 128);
}

}  // namespace
}  // namespace e2eaff::server
