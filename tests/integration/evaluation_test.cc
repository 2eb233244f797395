// Evaluation and experiments over the real system: e2eaff-server in
// evaluation mode with real sim_worker processes (loopback gRPC, real
// physics), Admin.Evaluate, `e2eaffctl eval` and `e2eaffctl experiment` at a
// tiny budget (docs/EVALUATION.md).
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>
#include <tuple>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

namespace fs = std::filesystem;

// The tiny run with short episodes (24 control steps) so evaluations are quick.
nlohmann::json EvalConfig(const std::string& catalogue) {
  nlohmann::json c = TinyRunConfig(catalogue);
  c["sim"] = {{"task", {{"episode_length", 24}}}};
  return c;
}

int RunCommand(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in, nullptr, false);
}

class Evaluation : public ::testing::Test {
 protected:
  void SetUp() override {
    catalogue_ = SharedCatalogueDir();
    ASSERT_FALSE(catalogue_.empty()) << "catalogue generation failed";
  }
  std::string catalogue_;
};

grpc::Status CallEvaluate(const std::string& address, const v1::EvaluateRequest& req, v1::EvaluateResponse* resp) {
  auto stub = v1::Admin::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  ctx.set_wait_for_ready(true);
  return stub->Evaluate(&ctx, req, resp);
}

// A scripted controller with known success: zero actions never close the
// drawer (it starts 0.2 m open and its spring holds it there), so every
// object's rate is exactly 0 over rounds x replicas episodes.
TEST_F(Evaluation, AdminEvaluateOnScriptedPolicyWithRealWorkers) {
  ServerHarness h("eval_zero");
  ASSERT_TRUE(h.StartServer(EvalConfig(catalogue_), {"--evaluate-policy", "zero", "--split", "train", "--rounds",
                                                     "3", "--replicas", "2"}));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.StartWorker());
  v1::EvaluateRequest req;
  req.set_split("test");
  v1::EvaluateResponse resp;
  grpc::Status st = CallEvaluate(h.address(), req, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_NE(st.error_message().find("split"), std::string::npos) << st.error_message();
  req.set_split("train");
  req.set_rounds(5);
  st = CallEvaluate(h.address(), req, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  req.set_rounds(0);  // = the server's
  st = CallEvaluate(h.address(), req, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message() << "\n" << h.server_log();
  EXPECT_EQ(resp.task(), v1::TASK_PUSH_DRAWER);
  EXPECT_EQ(resp.split(), "train");
  ASSERT_EQ(resp.objects_size(), 2);
  for (const auto& o : resp.objects()) {
    EXPECT_EQ(o.episodes(), 3 * 2) << o.object_id();
    EXPECT_EQ(o.successes(), 0) << o.object_id();
  }
  EXPECT_EQ(resp.average_success_rate(), 0.f);
  EXPECT_EQ(resp.master_percentage(), 0.f);
  // The result is also on disk, with the same counts.
  const nlohmann::json j = ReadJson(h.run_dir() + "/eval_train.json");
  ASSERT_FALSE(j.is_discarded());
  EXPECT_EQ(j["objects"][0]["episodes"], 6);
  EXPECT_TRUE(fs::exists(h.run_dir() + "/maps_train.json"));
}

// Known success of 1: with the drawer starting closed (start_q = 0) the
// criterion holds at the first step, so every episode succeeds — through the
// CLI, on the test split (whose assets the workers fetch by hash).
TEST_F(Evaluation, CliEvalReportsPerObjectRatesAsTableAndJson) {
  const std::string dir = fs::temp_directory_path() / ("e2eaff-eval-cli-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir + "/config.json") << EvalConfig(catalogue_).dump(2);
  const std::string ctl = BinaryPath("cli/e2eaffctl");
  const std::string cmd = ctl + " eval --policy zero --config " + dir + "/config.json --split test --rounds 2" +
                          " --replicas 2 --workers 1 --set sim.task.start_q=0 --set catalogue.select=stratified --run-dir " + dir + "/run --out " +
                          dir + "/result.json > " + dir + "/stdout.txt 2> " + dir + "/stderr.txt";
  ASSERT_EQ(RunCommand(cmd), 0) << ReadFile(dir + "/stderr.txt") << ReadFile(dir + "/run/server.log");
  const nlohmann::json j = ReadJson(dir + "/result.json");
  ASSERT_FALSE(j.is_discarded()) << ReadFile(dir + "/stderr.txt");
  EXPECT_EQ(j["split"], "test");
  ASSERT_EQ(j["objects"].size(), 2u);
  for (const auto& o : j["objects"]) {
    EXPECT_EQ(o["episodes"], 4);
    EXPECT_EQ(o["successes"], 4);
    EXPECT_NE(o["object_id"].get<std::string>().find("drawer"), std::string::npos);
  }
  EXPECT_DOUBLE_EQ(j["AR"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["MP"].get<double>(), 1.0);
  // Stratified: one drawer of each kind, each with its own AR / MP.
  ASSERT_EQ(j["by_subcategory"].size(), 2u) << j.dump();
  EXPECT_EQ(j["by_subcategory"][0]["subcategory"], "drawer_no_door");
  EXPECT_EQ(j["by_subcategory"][1]["subcategory"], "drawer_with_door");
  for (const auto& b : j["by_subcategory"]) {
    EXPECT_EQ(b["objects"], 1);
    EXPECT_DOUBLE_EQ(b["AR"].get<double>(), 1.0);
  }
  // Each object names its handle kind, and the kinds are grouped.
  int grouped = 0;
  for (const auto& b : j["by_handle_kind"]) grouped += b["objects"].get<int>();
  EXPECT_EQ(grouped, 2) << j.dump();
  for (const auto& o : j["objects"]) EXPECT_TRUE(o.contains("handle_kind")) << o.dump();
  const std::string table = ReadFile(dir + "/stdout.txt");
  EXPECT_NE(table.find("AR 100.0 %  MP 100.0 %"), std::string::npos) << table;
  EXPECT_NE(table.find("drawer_with_door  AR 100.0 %  MP 100.0 %  (1 objects)"), std::string::npos) << table;
  // A checkpoint that does not exist is an error naming it, not a hang.
  EXPECT_NE(RunCommand(ctl + " eval --checkpoint " + dir + "/nope.e2ck --config " + dir +
                       "/config.json --workers 1 --run-dir " + dir + "/run2 > /dev/null 2> " + dir + "/err2.txt"),
            0);
  EXPECT_NE(ReadFile(dir + "/err2.txt").find("nope.e2ck"), std::string::npos) << ReadFile(dir + "/err2.txt");
}

// A policy-only export (e2eaffctl export-policy) of a trained checkpoint is a
// fraction of its size, evaluates alone (no run directory beside it: the run's
// configuration and environment spec travel inside) with exactly the counts of
// its source checkpoint under the same evaluation seed, and cannot resume a run.
TEST_F(Evaluation, PolicyExportEvaluatesAloneLikeItsCheckpoint) {
  ServerHarness h("export_train");
  nlohmann::json cfg = EvalConfig(catalogue_);
  cfg["server"]["max_iterations"] = 2;
  cfg["sim"]["task"]["start_q"] = 0.05;  // some episodes succeed, some not: counts that can differ
  ASSERT_TRUE(h.StartServer(cfg, {"--spawn-workers", "1"}));
  const int status = h.server().Wait(std::chrono::seconds(240));
  ASSERT_TRUE(status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0) << h.server_log();
  const std::string ckpt = h.run_dir() + "/checkpoints/ckpt-0000000002.e2ck";
  ASSERT_TRUE(fs::exists(ckpt)) << h.server_log();
  const std::string dir = fs::temp_directory_path() / ("e2eaff-export-" + std::to_string(getpid()));
  fs::create_directories(dir + "/results");
  const std::string ctl = BinaryPath("cli/e2eaffctl");
  const std::string exported = dir + "/results/push_drawer-rlafford-s7.e2ck";
  ASSERT_EQ(RunCommand(ctl + " export-policy --checkpoint " + ckpt + " --out " + exported + " 2> " + dir + "/export.txt"), 0)
      << ReadFile(dir + "/export.txt");
  EXPECT_NE(ReadFile(dir + "/export.txt").find("iteration 2"), std::string::npos) << ReadFile(dir + "/export.txt");
  EXPECT_LT(fs::file_size(exported), fs::file_size(ckpt));  // (tiny networks: the rollout storage dominates less)
  // The same evaluation of both files: the source with its run's config.json
  // beside it, the export with nothing beside it.
  auto eval = [&](const std::string& file, const std::string& name) {
    const std::string cmd = ctl + " eval --checkpoint " + file + " --split test --rounds 1 --replicas 2 --workers 1 --seed 11" +
                            " --run-dir " + dir + "/" + name + " --out " + dir + "/" + name + ".json > /dev/null 2> " +
                            dir + "/" + name + ".txt";
    EXPECT_EQ(RunCommand(cmd), 0) << ReadFile(dir + "/" + name + ".txt") << ReadFile(dir + "/" + name + "/server.log");
    return ReadJson(dir + "/" + name + ".json");
  };
  const nlohmann::json a = eval(ckpt, "source");
  const nlohmann::json b = eval(exported, "export");
  ASSERT_FALSE(a.is_discarded() || b.is_discarded());
  EXPECT_NE(ReadFile(dir + "/export.txt").find("embedded"), std::string::npos) << ReadFile(dir + "/export.txt");
  ASSERT_EQ(a["objects"].size(), b["objects"].size());
  for (size_t i = 0; i < a["objects"].size(); ++i) {
    EXPECT_EQ(a["objects"][i]["object_id"], b["objects"][i]["object_id"]);
    EXPECT_EQ(a["objects"][i]["successes"], b["objects"][i]["successes"]) << i;
  }
  EXPECT_EQ(a["AR"], b["AR"]);
  // The export's embedded physics were used, not this build's defaults.
  const nlohmann::json env = ReadJson(dir + "/export/eval_env_config.json");
  ASSERT_FALSE(env.is_discarded()) << ReadFile(dir + "/export/server.log");
  EXPECT_DOUBLE_EQ(env["task"]["start_q"].get<double>(), 0.05) << env.dump();
  // Served alone: --serve with no --config answers queries from the export.
  {
    const int port = FreePort();
    Process serve;
    ASSERT_TRUE(serve.Start({BinaryPath("server/e2eaff-server"), "--serve", exported, "--listen",
                             "127.0.0.1:" + std::to_string(port), "--run-dir", dir + "/serve"},
                            dir + "/serve.log"));
    std::string mesh;
    for (const auto& e : fs::recursive_directory_iterator(catalogue_))
      if (e.path().extension() == ".obj" && mesh.empty()) mesh = e.path().string();
    ASSERT_FALSE(mesh.empty());
    bool answered = false;
    WaitFor([&] {
      answered = RunCommand(ctl + " query-affordance " + mesh + " --server 127.0.0.1:" + std::to_string(port) +
                            " --out " + dir + "/q > " + dir + "/query.txt 2>&1") == 0;
      return answered;
    }, std::chrono::seconds(90));
    EXPECT_TRUE(answered) << ReadFile(dir + "/query.txt") << ReadFile(dir + "/serve.log");
    EXPECT_NE(ReadFile(dir + "/serve.log").find("embedded"), std::string::npos) << ReadFile(dir + "/serve.log");
    serve.Signal(SIGTERM);
    serve.Wait(std::chrono::seconds(30));
  }
  // Resuming a run from it is refused by name.
  ServerHarness r("export_resume");
  fs::create_directories(r.run_dir() + "/checkpoints");
  fs::copy_file(exported, r.run_dir() + "/checkpoints/ckpt-0000000002.e2ck");
  ASSERT_TRUE(r.StartServer(cfg, {"--spawn-workers", "1"}));
  r.server().Wait(std::chrono::seconds(120));
  EXPECT_NE(r.server_log().find("policy-only export"), std::string::npos) << r.server_log();
  // A file that is not a checkpoint: exit 2 naming it.
  std::ofstream(dir + "/junk.e2ck") << "junk";
  EXPECT_EQ(RunCommand(ctl + " export-policy --checkpoint " + dir + "/junk.e2ck --out " + dir + "/x.e2ck 2> " + dir +
                       "/junk.txt"),
            2);
  EXPECT_NE(ReadFile(dir + "/junk.txt").find("junk.e2ck"), std::string::npos) << ReadFile(dir + "/junk.txt");
  // --verify-checkpoint: the training checkpoint loads whole and reports its
  // state; the export and the junk file are refused, each named.
  const std::string server = BinaryPath("server/e2eaff-server");
  ASSERT_EQ(RunCommand(server + " --verify-checkpoint " + ckpt + " > " + dir + "/verify.json 2> " + dir + "/verify.txt"), 0)
      << ReadFile(dir + "/verify.txt");
  const nlohmann::json v = ReadJson(dir + "/verify.json");
  ASSERT_FALSE(v.is_discarded()) << ReadFile(dir + "/verify.json");
  EXPECT_EQ(v["iteration"], 2);
  EXPECT_GT(v["env_steps"].get<int64_t>(), 0);
  EXPECT_EQ(v["objects"].size(), 2u) << "one entry per training object (TinyRunConfig: 2)" << v.dump();
  for (const auto& o : v["objects"]) {
    EXPECT_GT(o["buffer_capacity"].get<int>(), 0) << o.dump();
    EXPECT_GE(o["success_rate"].get<double>(), 0.0) << o.dump();
  }
  EXPECT_EQ(RunCommand(server + " --verify-checkpoint " + exported + " > /dev/null 2> " + dir + "/verify_export.txt"), 2);
  EXPECT_NE(ReadFile(dir + "/verify_export.txt").find("policy-only export"), std::string::npos)
      << ReadFile(dir + "/verify_export.txt");
  EXPECT_EQ(RunCommand(server + " --verify-checkpoint " + dir + "/junk.e2ck > /dev/null 2> " + dir + "/verify_junk.txt"), 2);
  EXPECT_NE(ReadFile(dir + "/verify_junk.txt").find("junk.e2ck"), std::string::npos) << ReadFile(dir + "/verify_junk.txt");
}

// The scripted controllers evaluated like a policy (--policy script): the
// push script closes the drawers it is started in front of.
TEST_F(Evaluation, WorkerScriptsEvaluateAsAPolicy) {
  const std::string dir = fs::temp_directory_path() / ("e2eaff-eval-script-" + std::to_string(getpid()));
  fs::create_directories(dir);
  nlohmann::json cfg = TinyRunConfig(catalogue_);
  cfg["sim"] = {{"control", {{"mode", "end_effector"}}}, {"task", {{"episode_length", 150}}}};  // the push script closes at ~110
  std::ofstream(dir + "/config.json") << cfg.dump(2);
  const std::string ctl = BinaryPath("cli/e2eaffctl");
  const std::string cmd = ctl + " eval --policy script --config " + dir + "/config.json --split train --rounds 1" +
                          " --replicas 2 --workers 1 --run-dir " + dir + "/run --out " + dir + "/result.json > /dev/null 2> " +
                          dir + "/stderr.txt";
  ASSERT_EQ(RunCommand(cmd), 0) << ReadFile(dir + "/stderr.txt") << ReadFile(dir + "/run/server.log");
  const nlohmann::json j = ReadJson(dir + "/result.json");
  ASSERT_FALSE(j.is_discarded());
  EXPECT_GE(j["AR"].get<double>(), 0.5) << j.dump();
  // The zero policy in the same setting closes none: the script acted.
  ASSERT_EQ(RunCommand(ctl + " eval --policy zero --config " + dir + "/config.json --split train --rounds 1 --replicas 2" +
                       " --workers 1 --run-dir " + dir + "/run0 --out " + dir + "/zero.json > /dev/null 2>&1"),
            0);
  EXPECT_EQ(ReadJson(dir + "/zero.json")["AR"].get<double>(), 0.0);
}

// The experiment pipeline at a tiny budget: train (2 iterations) and evaluate
// the final checkpoint on train and test for two methods; the tables and the
// figures are well formed.
TEST_F(Evaluation, TinyExperimentProducesTablesAndFigures) {
  const std::string dir = fs::temp_directory_path() / ("e2eaff-exp-" + std::to_string(getpid()));
  fs::create_directories(dir);
  nlohmann::json base = EvalConfig(catalogue_);
  base["server"]["max_iterations"] = 2;
  std::ofstream(dir + "/base.json") << base.dump(2);
  const nlohmann::json preset = {
      {"description", "test"},
      {"base_config", "base.json"},
      {"time_budget_s", 0},
      {"workers", 1},
      {"eval", {{"rounds", 1}, {"replicas", 2}, {"workers", 1}}},
      {"methods",
       {{"rlafford", nlohmann::json::array()},
        {"two_stage", {"learner.variant.mode=two_stage", "learner.variant.two_stage_rl_iterations=1",
                       "learner.variant.two_stage_cp_rounds=1"}}}},
      // Applied after the method's: the last two_stage_cp_rounds wins.
      {"method_task_set", {{"two_stage", {{"push_drawer", {"learner.variant.two_stage_cp_rounds=2"}},
                                          {"close_door", {"learner.variant.two_stage_cp_rounds=3"}}}}}}};
  std::ofstream(dir + "/preset.json") << preset.dump(2);
  const std::string ctl = BinaryPath("cli/e2eaffctl");
  const std::string out = dir + "/out";
  ASSERT_EQ(RunCommand(ctl + " experiment run --preset " + dir + "/preset.json --method all --task push_drawer" +
                       " --out " + out + " > " + dir + "/stdout.txt 2> " + dir + "/stderr.txt"),
            0)
      << ReadFile(dir + "/stderr.txt");
  for (const std::string m : {"rlafford", "two_stage"}) {
    const nlohmann::json r = ReadJson(out + "/" + m + "/push_drawer/s1/result.json");
    ASSERT_FALSE(r.is_discarded()) << m << ReadFile(dir + "/stderr.txt");
    EXPECT_EQ(r["iterations"], 2) << m;
    const auto& ov = r["overrides"];
    EXPECT_EQ(std::count(ov.begin(), ov.end(), "learner.variant.two_stage_cp_rounds=2"), m == "two_stage" ? 1 : 0)
        << ov.dump();
    EXPECT_EQ(std::count(ov.begin(), ov.end(), "learner.variant.two_stage_cp_rounds=3"), 0) << ov.dump();
    for (const std::string split : {"train", "test"}) {
      ASSERT_EQ(r[split]["objects"].size(), 2u) << m << " " << split;
      for (const auto& o : r[split]["objects"]) EXPECT_EQ(o["episodes"], 2) << m << " " << split;
      EXPECT_GE(r[split]["AR"].get<double>(), 0.0);
      EXPECT_LE(r[split]["AR"].get<double>(), 1.0);
    }
  }
  const std::string md = ReadFile(out + "/tables.md");
  EXPECT_NE(md.find("Table 1: average success rate (AR)"), std::string::npos) << md;
  EXPECT_NE(md.find("Table 2: master percentage (MP)"), std::string::npos) << md;
  EXPECT_NE(md.find("Table 3: ablations, AR"), std::string::npos) << md;
  // Measured cells beside the paper's numbers; unmeasured tasks are dashes.
  EXPECT_TRUE(std::regex_search(md, std::regex(R"(\| this method \| — \(97\.2\) \| — \(94\.3\) \| — \(51\.9\) \| — \(34\.4\) \| [0-9]+\.[0-9] \(97\.2\) \| [0-9]+\.[0-9] \(94\.9\) \|)")))
      << md;
  EXPECT_TRUE(std::regex_search(md, std::regex(R"(\| two stage \|( [^|]+ \|){4} [0-9]+\.[0-9] \(91\.9\) \|)"))) << md;
  // Every row of a table has 1 + 8 cells.
  std::istringstream lines(md);
  std::string line;
  int rows = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("| ", 0) != 0 || line.find("| method |") == 0 || line.find("budget") != std::string::npos) continue;
    if (line.find(" | push_drawer | ") != std::string::npos) continue;  // the runs table
    EXPECT_EQ(std::count(line.begin(), line.end(), '|'), 10) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 3 + 3 + 4 + 4);
  for (const char* png : {"/fig4_affordance_maps.png", "/fig5_vs_two_stage.png", "/curves_push_drawer.png"}) {
    const std::string bytes = ReadFile(out + png);
    ASSERT_GT(bytes.size(), 1000u) << png;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << png;
  }
  // A method_task_set naming a method the preset lacks is refused by name.
  nlohmann::json bad = preset;
  bad["method_task_set"] = {{"two_stages", {{"push_drawer", {"seed=3"}}}}};
  std::ofstream(dir + "/bad.json") << bad.dump(2);
  EXPECT_NE(RunCommand(ctl + " experiment run --preset " + dir + "/bad.json --method rlafford --task push_drawer --out " +
                       dir + "/bad_out 2> " + dir + "/bad.txt"),
            0);
  EXPECT_NE(ReadFile(dir + "/bad.txt").find("method_task_set: 'two_stages' is not one of methods"), std::string::npos)
      << ReadFile(dir + "/bad.txt");
  // `experiment table` regenerates the same file.
  ASSERT_EQ(RunCommand(ctl + " experiment table " + out + " > " + dir + "/table.txt 2>/dev/null"), 0);
  EXPECT_EQ(ReadFile(out + "/tables.md"), md);
}

// metrics.jsonl's rows as (iteration, value loss, mean reward): what a run's
// learning did, to compare runs.
std::vector<std::tuple<int64_t, double, double>> LearningRows(const std::string& run_dir) {
  std::vector<std::tuple<int64_t, double, double>> rows;
  std::ifstream in(run_dir + "/metrics.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    const nlohmann::json r = nlohmann::json::parse(line, nullptr, false);
    if (r.is_object())
      rows.emplace_back(r.value("iteration", int64_t{0}), r.value("value_loss", 0.0), r.value("mean_reward", 0.0));
  }
  return rows;
}

// A grid of two seeds killed (runner, server and workers: the whole process
// group, as a session ending does) in the middle of its first cell's
// training: `experiment status` shows the cell interrupted and the other not
// started; a rerun resumes the cell from its checkpoint (its iterations up
// to the checkpoint kept, not retrained) and finishes the grid with tables
// of both seeds. The cell that ran after the interruption learns exactly as
// in an uninterrupted grid. The resumed cell continues rather than repeats:
// the workers are stateless, so the episodes in flight at the kill start
// again from reset (docs/EVALUATION.md, "Experiment grids").
TEST_F(Evaluation, InterruptedGridResumesCellByCell) {
  const std::string dir = fs::temp_directory_path() / ("e2eaff-grid-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  nlohmann::json base = EvalConfig(catalogue_);
  base["server"]["max_iterations"] = 30;
  base["server"]["schedule"] = "sync";  // one worker, no policy lag: a resumed run equals an uninterrupted one
  std::ofstream(dir + "/base.json") << base.dump(2);
  const nlohmann::json preset = {{"base_config", "base.json"},
                                 {"workers", 1},
                                 {"seeds", {1, 2}},
                                 {"eval", {{"rounds", 1}, {"replicas", 1}, {"workers", 1}}},
                                 {"methods", {{"rlafford", nlohmann::json::array()}}}};
  std::ofstream(dir + "/preset.json") << preset.dump(2);
  const std::string ctl = BinaryPath("cli/e2eaffctl");
  auto run = [&](const std::string& out) {
    return ctl + " experiment run --preset " + dir + "/preset.json --method rlafford --task push_drawer --no-figures" +
           " --out " + out;
  };
  ASSERT_EQ(RunCommand(run(dir + "/whole") + " > /dev/null 2> " + dir + "/whole.txt"), 0) << ReadFile(dir + "/whole.txt");
  const std::string whole = ReadFile(dir + "/whole/tables.md");

  // The interrupted grid: its own session (process group) so that one kill takes it all.
  const std::string cut = dir + "/cut";
  ASSERT_EQ(RunCommand("setsid sh -c 'echo $$ > " + dir + "/pgid; exec " + run(cut) + "' > /dev/null 2> " + dir +
                       "/cut1.txt &"),
            0);
  const std::string metrics = cut + "/rlafford/push_drawer/s1/train/metrics.jsonl";
  auto rows = [&] {
    std::ifstream in(metrics);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) n += line.empty() ? 0 : 1;
    return n;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(static_cast<int>(180 * TimeScale()));
  while (rows() < 3 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const int pgid = std::atoi(ReadFile(dir + "/pgid").c_str());
  ASSERT_GT(pgid, 1);
  ASSERT_GE(rows(), 3) << ReadFile(dir + "/cut1.txt");
  ASSERT_LT(rows(), 30) << "the first cell finished before the kill";
  kill(-pgid, SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  EXPECT_FALSE(fs::exists(cut + "/rlafford/push_drawer/s1/result.json"));

  ASSERT_EQ(RunCommand(ctl + " experiment status " + cut + " > " + dir + "/status.txt 2>&1"), 0);
  const std::string status = ReadFile(dir + "/status.txt");
  EXPECT_TRUE(std::regex_search(status, std::regex(R"(rlafford +push_drawer +1 +interrupted +iteration [0-9]+ of 30)")))
      << status;
  EXPECT_TRUE(std::regex_search(status, std::regex(R"(rlafford +push_drawer +2 +not started)"))) << status;
  EXPECT_NE(status.find("2 cells: 0 done, 0 running, 1 interrupted, 1 not started"), std::string::npos) << status;

  ASSERT_EQ(RunCommand(run(cut) + " > /dev/null 2> " + dir + "/cut2.txt"), 0) << ReadFile(dir + "/cut2.txt");
  std::smatch resumed_at;
  const std::string log1 = ReadFile(cut + "/rlafford/push_drawer/s1/train/server.log");
  ASSERT_TRUE(std::regex_search(log1, resumed_at, std::regex(R"(resumed from \S+ \(iteration ([0-9]+),)"))) << log1;
  const size_t checkpoint = std::stoul(resumed_at[1].str());
  EXPECT_GE(checkpoint, 1u);
  EXPECT_LT(checkpoint, 30u);
  for (int seed : {1, 2}) {
    const std::string cell = "/rlafford/push_drawer/s" + std::to_string(seed) + "/result.json";
    EXPECT_EQ(ReadJson(cut + cell)["iterations"], 30) << seed;
    EXPECT_EQ(ReadJson(cut + cell)["seed"], seed);
    EXPECT_EQ(ReadJson(cut + cell)["env_steps"], ReadJson(dir + "/whole" + cell)["env_steps"]) << seed;
    const std::string exported = cut + "/exports/push_drawer-rlafford-s" + std::to_string(seed) + ".e2ck";
    EXPECT_EQ(ReadJson(cut + cell)["policy_export"], exported);
    EXPECT_TRUE(fs::exists(exported) && fs::file_size(exported) > 1000u) << exported;
  }
  const std::string cell_dir = "/rlafford/push_drawer/s";
  const auto whole1 = LearningRows(dir + "/whole" + cell_dir + "1/train"), cut1 = LearningRows(cut + cell_dir + "1/train");
  ASSERT_EQ(whole1.size(), 30u);
  ASSERT_EQ(cut1.size(), 30u) << "one row per iteration: none lost, none repeated";
  for (size_t i = 0; i < checkpoint; ++i) EXPECT_EQ(cut1[i], whole1[i]) << "iteration " << i + 1 << ", kept";
  for (size_t i = 0; i < 30; ++i) EXPECT_EQ(std::get<0>(cut1[i]), static_cast<int64_t>(i + 1));
  EXPECT_EQ(LearningRows(cut + cell_dir + "2/train"), LearningRows(dir + "/whole" + cell_dir + "2/train"));
  const std::string resumed = ReadFile(cut + "/tables.md");
  for (const std::string* md : {&whole, &resumed}) {
    EXPECT_TRUE(std::regex_search(*md, std::regex(R"(\| this method \| push_drawer \| train \| 1,2 \|)"))) << *md;
    EXPECT_TRUE(std::regex_search(*md, std::regex(R"(\| this method \| push_drawer \| test \| 1,2 \|)"))) << *md;
    EXPECT_TRUE(std::regex_search(*md, std::regex(R"(\| rlafford \| push_drawer \| 2 \| 0 \| [0-9]+ \| 30 \| 480 \|)")))
        << *md;
  }
  ASSERT_EQ(RunCommand(ctl + " experiment status " + cut + " > " + dir + "/status2.txt 2>&1"), 0);
  EXPECT_NE(ReadFile(dir + "/status2.txt").find("2 cells: 2 done"), std::string::npos) << ReadFile(dir + "/status2.txt");
}

// Multi-task PPO: one training over two tasks (a door and a drawer task, so
// workers run two env specs side by side, neither the base config's task),
// evaluated on each task's objects; the other tasks of --task all are
// skipped, and a rerun evaluates on the same finished training.
TEST_F(Evaluation, MultiTaskExperimentTrainsOnePolicyForEveryTask) {
  const std::string dir = fs::temp_directory_path() / ("e2eaff-mt-" + std::to_string(getpid()));
  fs::create_directories(dir);
  nlohmann::json base = EvalConfig(catalogue_);  // task push_drawer
  base["server"]["max_iterations"] = 2;
  std::ofstream(dir + "/base.json") << base.dump(2);
  const nlohmann::json preset = {
      {"base_config", "base.json"},
      {"workers", 1},
      {"eval", {{"rounds", 1}, {"replicas", 1}, {"workers", 1}}},
      {"methods",
       {{"multi_task", {"learner.variant.mode=no_cp", "learner.variant.multi_task=true", "catalogue.split=train+test",
                        "tasks=close_door, pull_drawer", "catalogue.max_objects=1", "replicas=1"}}}}};
  std::ofstream(dir + "/preset.json") << preset.dump(2);
  const std::string out = dir + "/out";
  const std::string run = BinaryPath("cli/e2eaffctl") + " experiment run --preset " + dir +
                          "/preset.json --method multi_task --no-figures --out " + out;
  ASSERT_EQ(RunCommand(run + " --task all > " + dir + "/stdout.txt 2> " + dir + "/stderr.txt"), 0)
      << ReadFile(dir + "/stderr.txt");
  const std::string train = out + "/multi_task/all_tasks/s1/train";
  EXPECT_EQ(ReadJson(train + "/config.json")["task"], "close_door") << "the first of the method's tasks";
  // 2 tasks x (1 train + 1 test object): one environment each, both tasks' rates logged.
  std::ifstream metrics(train + "/metrics.jsonl");
  std::string line, last;
  while (std::getline(metrics, line)) if (!line.empty()) last = line;
  const nlohmann::json row = nlohmann::json::parse(last, nullptr, false);
  ASSERT_TRUE(row.contains("mean_success_by_task")) << last;
  EXPECT_EQ(row["mean_success_by_task"].size(), 2u) << last;
  EXPECT_TRUE(row["mean_success_by_task"].contains("pull_drawer")) << last;
  EXPECT_TRUE(fs::exists(train + "/env_config_pull_drawer.json"));
  std::string checkpoint;
  for (const std::string task : {"close_door", "pull_drawer"}) {
    const nlohmann::json r = ReadJson(out + "/multi_task/" + task + "/s1/result.json");
    ASSERT_FALSE(r.is_discarded()) << task << ReadFile(dir + "/stderr.txt");
    EXPECT_EQ(r["iterations"], 2) << task;
    if (checkpoint.empty()) checkpoint = r["checkpoint"];
    EXPECT_EQ(r["checkpoint"], checkpoint) << "one policy for both tasks";
    for (const std::string split : {"train", "test"}) {
      // Evaluated on this task's family: base.json's max_objects (2) per split.
      ASSERT_EQ(r[split]["objects"].size(), 2u) << task << " " << split;
      for (const auto& o : r[split]["objects"]) {
        const std::string id = o["object_id"];
        EXPECT_EQ(id.find("drawer") != std::string::npos, task == "pull_drawer") << task << " " << id;
      }
    }
  }
  for (const char* skipped : {"open_door", "push_drawer"}) EXPECT_FALSE(fs::exists(out + "/multi_task/" + skipped));
  // A rerun with one task's result gone evaluates it on the recorded training.
  fs::remove(out + "/multi_task/pull_drawer/s1/result.json");
  ASSERT_EQ(RunCommand(run + " --task pull_drawer > /dev/null 2> " + dir + "/stderr2.txt"), 0)
      << ReadFile(dir + "/stderr2.txt");
  EXPECT_NE(ReadFile(dir + "/stderr2.txt").find("records the finished training"), std::string::npos)
      << ReadFile(dir + "/stderr2.txt");
  EXPECT_EQ(ReadJson(out + "/multi_task/pull_drawer/s1/result.json")["checkpoint"], checkpoint);

  // `e2eaffctl eval --task` picks one of the run's tasks, and only one of
  // them; the evaluation runs the environment spec the training recorded for
  // that task (edited here, so it differs from this build's defaults).
  nlohmann::json spec = ReadJson(train + "/env_config_pull_drawer.json");
  ASSERT_TRUE(spec.is_object());
  spec["physics"]["substeps"] = 11;
  std::ofstream(train + "/env_config_pull_drawer.json") << spec.dump(2);
  const std::string eval = BinaryPath("cli/e2eaffctl") + " eval --checkpoint " + checkpoint +
                           " --split test --rounds 1 --replicas 1 --workers 1 --set catalogue.max_objects=1";
  ASSERT_EQ(RunCommand(eval + " --task pull_drawer --out " + dir + "/pull.json --run-dir " + dir +
                       "/pull_eval > /dev/null 2> " + dir + "/e1.txt"),
            0)
      << ReadFile(dir + "/e1.txt");
  EXPECT_EQ(ReadJson(dir + "/pull_eval/eval_env_config.json")["physics"]["substeps"], 11);
  const nlohmann::json pull = ReadJson(dir + "/pull.json");
  ASSERT_EQ(pull["objects"].size(), 1u) << pull;
  EXPECT_EQ(pull["task"], "pull_drawer");
  EXPECT_NE(pull["objects"][0]["object_id"].get<std::string>().find("drawer"), std::string::npos) << pull;
  EXPECT_NE(RunCommand(eval + " --task push_drawer > /dev/null 2> " + dir + "/e2.txt"), 0);
  EXPECT_NE(ReadFile(dir + "/e2.txt").find("is not one of tasks"), std::string::npos) << ReadFile(dir + "/e2.txt");
}

}  // namespace
}  // namespace e2eaff::testing
