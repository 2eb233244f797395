// Replays the committed fuzz corpus (tests/fuzz/corpus/<target>/*: seeds and
// the inputs of crashes found and fixed) through every fuzz target's entry
// function, compiled as the rest of the suite is (gcc; ASan + UBSan under
// E2EAFF_SANITIZE). A regression aborts the test binary (FuzzCheck) or is
// reported by the sanitizers. Every target must have a non-empty corpus.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {
namespace {

namespace fs = std::filesystem;

std::string CorpusRoot() {
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  return std::string(src ? src : E2EAFF_SOURCE_DIR_DEFAULT) + "/tests/fuzz/corpus";
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class FuzzCorpusTest : public ::testing::TestWithParam<FuzzTarget> {};

TEST_P(FuzzCorpusTest, EveryCorpusFileRuns) {
  const FuzzTarget& target = GetParam();
  const fs::path dir = fs::path(CorpusRoot()) / target.name;
  ASSERT_TRUE(fs::is_directory(dir)) << dir << " is missing";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty()) << dir << " holds no corpus file";
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    const std::string bytes = ReadBytes(f);
    EXPECT_EQ(target.entry(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), 0);
  }
}

std::string TargetName(const ::testing::TestParamInfo<FuzzTarget>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(Targets, FuzzCorpusTest, ::testing::ValuesIn(AllFuzzTargets()), TargetName);
INSTANTIATE_TEST_SUITE_P(TorchTargets, FuzzCorpusTest, ::testing::ValuesIn(TorchFuzzTargets()), TargetName);

}  // namespace
}  // namespace e2eaff::fuzz
