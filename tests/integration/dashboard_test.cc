// The HTTP front of a real training server (server/http_dashboard.h): the
// JSON API, /metrics, the token, errors, the port check, and the page in
// Debian's headless Chromium (dashboard/tests/browser_test.mjs).
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <httplib.h>

#include "e2eaff/v1/affordance.grpc.pb.h"
#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

namespace fs = std::filesystem;
using std::chrono::seconds;

constexpr char kToken[] = "dash-token-42";

nlohmann::json Json(const httplib::Result& r) {
  return r ? nlohmann::json::parse(r->body, nullptr, false) : nlohmann::json();
}

// One training server with --http and a token, two spawned workers, shared
// by the tests of this file (its start-up is the slow part).
class DashboardTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string catalogue = SharedCatalogueDir();
    ASSERT_FALSE(catalogue.empty());
    harness_ = new ServerHarness("dashboard");
    harness_->token_file = harness_->run_dir() + "/token";
    std::ofstream(harness_->token_file) << kToken << "\n";
    http_port_ = FreePort();
    ASSERT_TRUE(harness_->StartServer(TinyRunConfig(catalogue),
                                      {"--spawn-workers", "2", "--http", std::to_string(http_port_)}));
    ASSERT_TRUE(harness_->WaitForIteration(3, seconds(180))) << harness_->server_log();
  }
  static void TearDownTestSuite() {
    delete harness_;
    harness_ = nullptr;
  }

  static httplib::Client Client() {
    httplib::Client c("127.0.0.1", http_port_);
    c.set_read_timeout(Scaled(seconds(10)));
    return c;
  }
  static httplib::Headers Auth() { return {{"Authorization", std::string("Bearer ") + kToken}}; }

  static ServerHarness* harness_;
  static int http_port_;
};
ServerHarness* DashboardTest::harness_ = nullptr;
int DashboardTest::http_port_ = 0;

TEST_F(DashboardTest, TheTokenGuardsTheDataButNotThePage) {
  auto c = Client();
  auto none = c.Get("/api/status");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_NE(Json(none).value("error", "").find("token"), std::string::npos) << none->body;
  auto wrong = c.Get("/metrics", {{"Authorization", "Bearer nope"}});
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  auto by_param = c.Get(std::string("/api/status?token=") + kToken);
  ASSERT_TRUE(by_param);
  EXPECT_EQ(by_param->status, 200);
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(page->body.find("e2eaff dashboard"), std::string::npos);
  for (const char* lib : {"/static/app.js", "/static/uPlot.iife.min.js", "/static/three.module.js",
                          "/static/three.core.js", "/static/OrbitControls.js", "/static/licenses/three.txt"}) {
    auto r = c.Get(lib);
    ASSERT_TRUE(r) << lib;
    EXPECT_EQ(r->status, 200) << lib;
    EXPECT_GT(r->body.size(), 100u) << lib;
  }
}

TEST_F(DashboardTest, StatusCurvesObjectsWorkersAndConfig) {
  auto c = Client();
  const nlohmann::json st = Json(c.Get("/api/status", Auth()));
  ASSERT_TRUE(st.is_object());
  EXPECT_EQ(st.value("mode", ""), "train");
  EXPECT_GE(std::stoll(st.value("iteration", "0")), 3);  // int64: a string in proto3 JSON
  ASSERT_EQ(st["objects"].size(), 2u);
  EXPECT_GT(st.value("env_steps_per_second", 0.0), 0.0);

  const nlohmann::json fields = Json(c.Get("/api/curves/fields", Auth()));
  ASSERT_TRUE(fields.contains("fields")) << fields.dump();
  const auto& names = fields["fields"];
  for (const char* f : {"mean_success_train", "env_steps", "reward_terms_mean.dist", "core_seconds_per_1k_steps.ppo"})
    EXPECT_NE(std::find(names.begin(), names.end(), f), names.end()) << f;

  auto curves = Json(c.Get("/api/curves?fields=mean_success_train,env_steps", Auth()));
  ASSERT_TRUE(curves.contains("series")) << curves.dump();
  const auto& its = curves["series"]["iteration"];
  ASSERT_GE(its.size(), 3u);
  EXPECT_EQ(curves["series"]["mean_success_train"].size(), its.size());
  EXPECT_EQ(curves["series"]["env_steps"].size(), its.size());
  for (size_t i = 1; i < its.size(); ++i) EXPECT_LT(its[i - 1].get<int64_t>(), its[i].get<int64_t>());
  // Incremental polling: only the rows after the given iteration.
  const int64_t last = curves["last_iteration"].get<int64_t>();
  auto tail = Json(c.Get("/api/curves?fields=env_steps&from=" + std::to_string(last), Auth()));
  ASSERT_GE(tail["series"]["iteration"].size(), 1u);
  EXPECT_GE(tail["series"]["iteration"][0].get<int64_t>(), last);
  // Thinning keeps the last row.
  auto thin = Json(c.Get("/api/curves?fields=env_steps&max_points=2", Auth()));
  EXPECT_LE(thin["series"]["iteration"].size(), 3u);

  const nlohmann::json objects = Json(c.Get("/api/objects", Auth()));
  ASSERT_EQ(objects["objects"].size(), 2u);
  const std::string id = objects["objects"][0].value("object_id", "");
  EXPECT_FALSE(objects["objects"][0].value("subcategory", "").empty());
  auto map = Json(c.Get("/api/objects/" + id + "/map", Auth()));
  ASSERT_TRUE(map.contains("points")) << map.dump();
  const size_t n = map["points"].size();
  EXPECT_GT(n, 16u);
  EXPECT_EQ(map["scores"].size(), n);
  EXPECT_EQ(map["target_mask"].size(), n);
  EXPECT_EQ(map["points"][0].size(), 3u);

  const nlohmann::json workers = Json(c.Get("/api/workers", Auth()));
  ASSERT_EQ(workers["workers"].size(), 2u);
  int64_t steps = 0;
  for (const auto& w : workers["workers"]) steps += std::stoll(w.value("env_steps", "0"));
  EXPECT_GT(steps, 0);

  const nlohmann::json cfg = Json(c.Get("/api/config", Auth()));
  EXPECT_EQ(cfg.value("task", ""), "push_drawer");
}

TEST_F(DashboardTest, BadRequestsGetErrorsThatNameTheProblem) {
  auto c = Client();
  auto unknown_field = c.Get("/api/curves?fields=mean_success_train,no_such_curve", Auth());
  ASSERT_TRUE(unknown_field);
  EXPECT_EQ(unknown_field->status, 400);
  EXPECT_NE(Json(unknown_field).value("error", "").find("no_such_curve"), std::string::npos);
  auto bad_from = c.Get("/api/curves?from=yesterday", Auth());
  ASSERT_TRUE(bad_from);
  EXPECT_EQ(bad_from->status, 400);
  EXPECT_NE(Json(bad_from).value("error", "").find("from"), std::string::npos);
  auto bad_max = c.Get("/api/curves?max_points=1", Auth());
  ASSERT_TRUE(bad_max);
  EXPECT_EQ(bad_max->status, 400);
  const std::string long_id(5000, 'x');
  auto no_object = c.Get("/api/objects/" + long_id + "/map", Auth());
  ASSERT_TRUE(no_object);
  EXPECT_EQ(no_object->status, 404);
  EXPECT_LT(no_object->body.size(), 400u);  // the id is echoed cut
  auto no_path = c.Get("/api/nothing-here", Auth());
  ASSERT_TRUE(no_path);
  EXPECT_EQ(no_path->status, 404);
  EXPECT_NE(Json(no_path).value("error", "").find("/api/nothing-here"), std::string::npos);
  auto post = c.Post("/api/status", Auth(), "{}", "application/json");
  ASSERT_TRUE(post);
  EXPECT_GE(post->status, 400);
  // The server is still up and answering.
  auto again = c.Get("/api/status", Auth());
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
}

TEST_F(DashboardTest, MetricsInPrometheusTextFormat) {
  // One answered query, so the query histogram and counter have a sample.
  auto stub = v1::Affordance::NewStub(grpc::CreateChannel(harness_->address(), grpc::InsecureChannelCredentials()));
  v1::QueryRequest req;
  req.mutable_points()->add_shape(64);
  req.mutable_points()->add_shape(3);
  for (int i = 0; i < 64; ++i) {
    req.mutable_points()->add_values(0.01f * static_cast<float>(i % 8));
    req.mutable_points()->add_values(0.02f * static_cast<float>(i / 8));
    req.mutable_points()->add_values(0.5f);
  }
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(20)));
  v1::QueryResponse resp;
  ASSERT_TRUE(stub->Query(&ctx, req, &resp).ok());

  auto c = Client();
  auto r = c.Get("/metrics", Auth());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_NE(r->get_header_value("Content-Type").find("text/plain"), std::string::npos);
  const std::string& m = r->body;
  for (const char* line : {"# TYPE e2eaff_iteration gauge", "# TYPE e2eaff_env_steps_total counter",
                           "# TYPE e2eaff_query_latency_seconds histogram",
                           "# TYPE e2eaff_inference_latency_seconds histogram", "e2eaff_workers_connected 2",
                           "e2eaff_queries_total{code=\"OK\"} 1", "e2eaff_query_latency_seconds_count 1",
                           "e2eaff_object_success_rate{object_id=", "e2eaff_object_buffer_capacity{object_id="})
    EXPECT_NE(m.find(line), std::string::npos) << line << "\n" << m;
  // Line by line: comments are HELP/TYPE of a family before its samples;
  // every sample is NAME{labels} VALUE with a family declared and a number.
  const std::regex sample(R"(^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? (-?[0-9.eE+-]+|NaN|\+Inf|-Inf)$)");
  const std::regex type_line(R"(^# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|histogram|summary|untyped)$)");
  std::set<std::string> families, helped;
  std::istringstream lines(m);
  std::string line;
  int samples = 0;
  std::smatch sm;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    if (line.rfind("# HELP ", 0) == 0) {
      helped.insert(line.substr(7, line.find(' ', 7) - 7));
      continue;
    }
    if (std::regex_match(line, sm, type_line)) {
      families.insert(sm[1]);
      continue;
    }
    ASSERT_TRUE(std::regex_match(line, sm, sample)) << "not a sample line: " << line;
    std::string family = sm[1];
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string sfx = suffix;
      if (families.count(family) == 0 && family.size() > sfx.size() &&
          family.compare(family.size() - sfx.size(), sfx.size(), sfx) == 0) {
        family = family.substr(0, family.size() - sfx.size());
      }
    }
    EXPECT_TRUE(families.count(family) == 1 && helped.count(family) == 1) << "sample before its HELP/TYPE: " << line;
    EXPECT_EQ(family.rfind("e2eaff_", 0), 0u) << line;
    ++samples;
  }
  EXPECT_GT(samples, 40);
  ASSERT_TRUE(std::regex_search(m, sm, std::regex("e2eaff_inference_latency_seconds_count ([0-9]+)")));
  EXPECT_GT(std::stoll(sm[1]), 0);
  ASSERT_TRUE(std::regex_search(m, sm, std::regex("\ne2eaff_iteration ([0-9]+)")));
  EXPECT_GE(std::stoll(sm[1]), 3);
}

TEST_F(DashboardTest, AnHttpPortInUseIsAnErrorAtStart) {
  ServerHarness other("dashboard-port");
  ASSERT_TRUE(other.StartServer(TinyRunConfig(SharedCatalogueDir()), {"--http", std::to_string(http_port_)}));
  const int status = other.server().Wait(seconds(60));
  ASSERT_TRUE(WIFEXITED(status)) << other.server_log();
  EXPECT_EQ(WEXITSTATUS(status), 2) << other.server_log();
  EXPECT_NE(other.server_log().find("--http: cannot listen"), std::string::npos) << other.server_log();
}

// The page in a real browser. Needs Debian's chromium and the page's npm
// packages (scripts/install-deps.sh installs both); skipped, saying why,
// where either is missing. E2EAFF_DASHBOARD_SCREENSHOTS=DIR keeps the
// screenshots there (docs/dashboard/ holds the committed ones).
TEST_F(DashboardTest, BrowserRendersCurvesTablesAndTheMap) {
  const std::string chromium = std::getenv("CHROMIUM") ? std::getenv("CHROMIUM") : "/usr/bin/chromium";
  const std::string driver = SourcePath("dashboard/tests/browser_test.mjs");
  if (!fs::exists(chromium) || std::system("node --version > /dev/null 2>&1") != 0 ||
      !fs::exists(SourcePath("dashboard/node_modules/playwright-core"))) {
    GTEST_SKIP() << "needs " << chromium << ", node and dashboard/node_modules (bash scripts/install-deps.sh)";
  }
  const char* keep = std::getenv("E2EAFF_DASHBOARD_SCREENSHOTS");
  const std::string out = keep ? keep : harness_->run_dir() + "/screenshots";
  const std::string log = harness_->run_dir() + "/browser.log";
  const std::string cmd = "node " + driver + " --chromium " + chromium + " --objects 2 --out " + out +
                          " --url 'http://127.0.0.1:" + std::to_string(http_port_) + "/?token=" + kToken + "' > " +
                          log + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string text = ReadFile(log);
  if (WIFEXITED(rc) && WEXITSTATUS(rc) == 77) GTEST_SKIP() << text;  // Chromium cannot start here
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("PASS"), std::string::npos) << text;
  EXPECT_TRUE(fs::exists(out + "/dashboard.png") && fs::exists(out + "/map.png")) << text;
}

}  // namespace
}  // namespace e2eaff::testing
