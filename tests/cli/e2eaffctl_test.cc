// Runs the real e2eaffctl binary: --help / --version, dataset generate,
// inspect (text and JSON), cloud (PLY read back), and bad input with its
// exit codes (1 runtime failure, 2 usage).
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "e2eaff/version.h"
#include "geometry/ply_io.h"

namespace {

namespace fs = std::filesystem;

struct CmdResult {
  int rc = -1;
  std::string out;  // stdout + stderr
};

std::string Binary() {
  const char* b = std::getenv("E2EAFF_BINARY_DIR");
  return std::string(b ? b : ".") + "/cli/e2eaffctl";
}

CmdResult Exec(const std::string& args, bool with_stderr = true) {
  const std::string cmd = Binary() + " " + args + (with_stderr ? " 2>&1" : " 2>/dev/null");
  CmdResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string Tmp(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/e2eaffctl_test_" + std::to_string(getpid()) + "_" + name;
  fs::remove_all(d);
  return d;
}

TEST(E2eaffctlTest, HelpAndVersion) {
  ASSERT_TRUE(fs::exists(Binary())) << Binary();
  CmdResult h = Exec("--help");
  EXPECT_EQ(h.rc, 0);
  EXPECT_NE(h.out.find("dataset"), std::string::npos) << h.out;
  CmdResult v = Exec("--version");
  EXPECT_EQ(v.rc, 0);
  EXPECT_NE(v.out.find(E2EAFF_VERSION), std::string::npos) << v.out;
  CmdResult dh = Exec("dataset --help");
  EXPECT_EQ(dh.rc, 0);
  EXPECT_NE(dh.out.find("generate"), std::string::npos);
  EXPECT_NE(dh.out.find("inspect"), std::string::npos);
  EXPECT_NE(dh.out.find("cloud"), std::string::npos);
}

TEST(E2eaffctlTest, GenerateInspectCloud) {
  const std::string dir = Tmp("cat");
  CmdResult g = Exec("dataset generate --out " + dir + " --seed 11");
  ASSERT_EQ(g.rc, 0) << g.out;
  EXPECT_NE(g.out.find("[116/116]"), std::string::npos) << g.out;  // progress
  EXPECT_NE(g.out.find("generated 116 task objects"), std::string::npos) << g.out;
  ASSERT_TRUE(fs::exists(dir + "/catalogue.json"));

  CmdResult t = Exec("dataset inspect " + dir);
  ASSERT_EQ(t.rc, 0) << t.out;
  EXPECT_NE(t.out.find("one_door_left          11      3"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("drawer_with_door       22      8"), std::string::npos) << t.out;

  CmdResult j = Exec("dataset inspect " + dir + " --json", /*with_stderr=*/false);
  ASSERT_EQ(j.rc, 0);
  nlohmann::json js = nlohmann::json::parse(j.out, nullptr, false);
  ASSERT_FALSE(js.is_discarded()) << j.out.substr(0, 500);
  EXPECT_EQ(js["families"]["door"]["train"], 44);
  EXPECT_EQ(js["families"]["door"]["test"], 12);
  EXPECT_EQ(js["families"]["drawer"]["train"], 44);
  EXPECT_EQ(js["families"]["drawer"]["test"], 16);
  for (const char* s : {"one_door_left", "one_door_right", "two_door_left", "two_door_right"}) {
    EXPECT_EQ(js["subcategories"][s]["train"], 11) << s;
    EXPECT_EQ(js["subcategories"][s]["test"], 3) << s;
  }
  for (const char* s : {"drawer_no_door", "drawer_with_door"}) {
    EXPECT_EQ(js["subcategories"][s]["train"], 22) << s;
    EXPECT_EQ(js["subcategories"][s]["test"], 8) << s;
  }
  ASSERT_EQ(js["objects"].size(), 116u);
  EXPECT_TRUE(js["problems"].empty());

  // A smaller intermediate sampling keeps the test fast; output is 8192 points.
  const std::string cfg = Tmp("cloud.json");
  {
    FILE* f = fopen(cfg.c_str(), "w");
    fputs("{\"samples_per_part\": 32768, \"fps_points\": 49152}", f);
    fclose(f);
  }
  const std::string ply = Tmp("cloud.ply");
  CmdResult c = Exec("dataset cloud drawer_no_door_000 --catalogue " + dir + " --out " + ply + " --config " + cfg);
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("cache miss"), std::string::npos) << c.out;
  auto cloud = e2eaff::geometry::ReadPlyFile(ply);
  ASSERT_TRUE(cloud.ok()) << cloud.status();
  ASSERT_EQ(cloud->points.size(), 8192u);
  ASSERT_EQ(cloud->colors.size(), 8192u);
  ASSERT_EQ(cloud->uchar_properties.size(), 1u);
  EXPECT_EQ(cloud->uchar_properties[0].name, "mask");
  int on = 0;
  for (uint8_t m : cloud->uchar_properties[0].values) on += m;
  EXPECT_GT(on, 0);
  EXPECT_LT(on, 8192);
  CmdResult c2 = Exec("dataset cloud drawer_no_door_000 --catalogue " + dir + " --out " + ply + " --config " + cfg +
                " --ascii");
  ASSERT_EQ(c2.rc, 0) << c2.out;
  EXPECT_NE(c2.out.find("cache hit"), std::string::npos) << c2.out;
  auto ascii = e2eaff::geometry::ReadPlyFile(ply);
  ASSERT_TRUE(ascii.ok());
  EXPECT_EQ(ascii->points, cloud->points);

  // Bad input: exit code 1 and a message naming the problem.
  CmdResult unknown = Exec("dataset cloud no_such_object --catalogue " + dir + " --out " + ply);
  EXPECT_EQ(unknown.rc, 1);
  EXPECT_NE(unknown.out.find("no_such_object"), std::string::npos) << unknown.out;
  CmdResult missing_dir = Exec("dataset inspect " + dir + "_nope");
  EXPECT_EQ(missing_dir.rc, 1);
  EXPECT_NE(missing_dir.out.find("not a directory"), std::string::npos) << missing_dir.out;
  {
    FILE* f = fopen(cfg.c_str(), "w");
    fputs("{\"num_point\": 10}", f);
    fclose(f);
  }
  CmdResult bad_cfg = Exec("dataset cloud drawer_no_door_000 --catalogue " + dir + " --out " + ply + " --config " + cfg);
  EXPECT_EQ(bad_cfg.rc, 1);
  EXPECT_NE(bad_cfg.out.find("num_point"), std::string::npos) << bad_cfg.out;
  CmdResult bad_out = Exec("dataset cloud drawer_no_door_000 --catalogue " + dir + " --out /nonexistent_dir/x.ply");
  EXPECT_EQ(bad_out.rc, 1) << bad_out.out;
  // Refuses to generate into a foreign non-empty directory.
  CmdResult foreign = Exec("dataset generate --out " + fs::path(dir).parent_path().string() + " --quiet");
  EXPECT_EQ(foreign.rc, 1) << foreign.out;
  fs::remove_all(dir);
  fs::remove(cfg);
  fs::remove(ply);
}

TEST(E2eaffctlTest, UsageErrorsExitWithTwo) {
  EXPECT_EQ(Exec("").rc, 2);
  EXPECT_EQ(Exec("dataset").rc, 2);
  EXPECT_EQ(Exec("dataset generate").rc, 2);          // --out missing
  EXPECT_EQ(Exec("dataset generate --out x --seed banana").rc, 2);
  EXPECT_EQ(Exec("dataset cloud obj --out x.ply").rc, 2);  // --catalogue missing
  EXPECT_EQ(Exec("frobnicate").rc, 2);
}

}  // namespace
