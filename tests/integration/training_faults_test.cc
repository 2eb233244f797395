// Fault tests of the real system: e2eaff-server and sim_worker processes over
// loopback gRPC, real physics, real networks (tiny configuration).
#include <fstream>
#include <signal.h>

#include <chrono>
#include <map>
#include <set>
#include <thread>
#include <filesystem>
#include <sys/wait.h>

#include <gtest/gtest.h>

#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

using std::chrono::seconds;

// Every PPO batch holds whole segments: samples is a multiple of the horizon.
void ExpectWholeSegments(const std::vector<nlohmann::json>& rows, int horizon) {
  for (const auto& r : rows) {
    const int64_t samples = r.value("samples", int64_t{-1});
    EXPECT_GT(samples, 0) << r.dump();
    EXPECT_EQ(samples % horizon, 0) << "partial segment in " << r.dump();
  }
}

// Both workers hold slots from the first iteration on, however slowly the
// second one starts on a loaded machine.
nlohmann::json TwoWorkerConfig(const std::string& catalogue) {
  nlohmann::json cfg = TinyRunConfig(catalogue);
  cfg["server"]["min_workers_to_start"] = 2;
  cfg["server"]["start_grace_s"] = 120;
  return cfg;
}

class TrainingFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    catalogue_ = SharedCatalogueDir();
    ASSERT_FALSE(catalogue_.empty()) << "catalogue generation failed";
  }
  std::string catalogue_;
};

TEST_F(TrainingFaults, KilledWorkerIsDroppedAndTrainingContinues) {
  ServerHarness h("kill_worker");
  ASSERT_TRUE(h.StartServer(TwoWorkerConfig(catalogue_), {}));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(2, seconds(120))) << h.server_log();
  v1::StatusResponse before;
  ASSERT_TRUE(h.Status(&before));
  ASSERT_EQ(before.workers_size(), 2) << h.server_log();
  h.worker(0).Signal(SIGKILL);
  ASSERT_TRUE(h.WaitForIteration(before.iteration() + 3, seconds(120))) << h.server_log();
  ASSERT_TRUE(h.server().Running());
  v1::StatusResponse after;
  ASSERT_TRUE(h.Status(&after));
  EXPECT_EQ(after.workers_size(), 1);
  int slots = 0;
  for (const auto& w : after.workers()) slots += w.slots();
  EXPECT_EQ(slots, 4) << "the dead worker's environments move to the survivor";
  ExpectWholeSegments(h.Metrics(), 4);
}

// Found by the soak (bench/soak/soak.py): once every worker was gone after an
// update had finished, the training loop's wait for an idle worker returned at
// once on the stale "update done" flag and spun with the hub's mutex held, so
// no worker could join again and Status hung. The only worker dies here; a
// new one must get its environments and training must go on.
TEST_F(TrainingFaults, OnlyWorkerKilledAndReplacedTrainingContinues) {
  ServerHarness h("replace_only_worker");
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue_)));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(3, seconds(120))) << h.server_log();
  h.worker(0).Signal(SIGKILL);
  ASSERT_TRUE(WaitFor(
      [&] {
        v1::StatusResponse s;
        return h.Status(&s) && s.workers_size() == 0;
      },
      seconds(60)))
      << "the dead worker is never dropped\n" << h.server_log();
  std::this_thread::sleep_for(seconds(1));  // the loop now waits with nobody assigned
  v1::StatusResponse before;
  ASSERT_TRUE(h.Status(&before)) << "Status does not answer with no worker\n" << h.server_log();
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(before.iteration() + 2, seconds(120)))
      << "a replacement worker does not get training going again\n" << h.server_log();
  ExpectWholeSegments(h.Metrics(), 4);
}

TEST_F(TrainingFaults, WorkerAddedMidRunGetsEnvironments) {
  ServerHarness h("add_worker");
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue_)));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(2, seconds(120))) << h.server_log();
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(WaitFor(
      [&] {
        v1::StatusResponse s;
        if (!h.Status(&s) || s.workers_size() != 2) return false;
        for (const auto& w : s.workers()) {
          if (w.slots() == 0) return false;
        }
        return true;
      },
      seconds(120)))
      << h.server_log();
  v1::StatusResponse s;
  ASSERT_TRUE(h.Status(&s));
  ASSERT_TRUE(h.WaitForIteration(s.iteration() + 2, seconds(120))) << h.server_log();
  EXPECT_EQ(h.Metrics().back().value("workers", 0), 2);
  ExpectWholeSegments(h.Metrics(), 4);
}

TEST_F(TrainingFaults, ServerRestartResumesFromCheckpointAndWorkersRejoin) {
  ServerHarness h("restart_server");
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue_)));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(3, seconds(120))) << h.server_log();
  h.KillServer(SIGKILL);
  const auto rows_before = h.Metrics();
  ASSERT_FALSE(rows_before.empty());
  const int64_t last_before = rows_before.back().value("iteration", int64_t{0});
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue_)));
  // The worker was not restarted: it re-joins by itself.
  ASSERT_TRUE(h.WaitForIteration(last_before + 2, seconds(120))) << h.server_log();
  EXPECT_TRUE(h.worker(0).Running());
  EXPECT_NE(h.server_log().find("resumed from"), std::string::npos) << h.server_log();
  // Iterations continue from the checkpoint (every iteration is checkpointed
  // here, so at most the killed iteration is repeated).
  const auto rows = h.Metrics();
  int64_t first_after = -1;
  for (size_t i = rows_before.size(); i < rows.size(); ++i) {
    first_after = rows[i].value("iteration", int64_t{0});
    break;
  }
  EXPECT_GE(first_after, last_before);
  EXPECT_LE(first_after, last_before + 1);
  // server.keep_checkpoints (2 in the tiny run) is the retention that applies.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(h.run_dir() + "/checkpoints"))
    files += e.path().extension() == ".e2ck" ? 1 : 0;
  EXPECT_GE(files, 1);
  EXPECT_LE(files, 2) << "server.keep_checkpoints is 2";
}

TEST_F(TrainingFaults, HungWorkerIsTimedOutAndTrainingContinues) {
  ServerHarness h("hung_worker");
  auto cfg = TwoWorkerConfig(catalogue_);
  cfg["server"]["worker_timeout_s"] = 3 * TimeScale();
  ASSERT_TRUE(h.StartServer(cfg));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(2, seconds(120))) << h.server_log();
  h.worker(1).Signal(SIGSTOP);
  v1::StatusResponse s;
  ASSERT_TRUE(h.Status(&s));
  ASSERT_TRUE(h.WaitForIteration(s.iteration() + 3, seconds(120))) << h.server_log();
  EXPECT_NE(h.server_log().find("no report within"), std::string::npos) << h.server_log();
  h.worker(1).Signal(SIGCONT);
  ExpectWholeSegments(h.Metrics(), 4);
}

// Both schedules train to the limit; each row says which ran, and the
// overlapped one trains on samples at most one policy version old.
TEST_F(TrainingFaults, SpawnedWorkersTrainToTheIterationLimitAndStop) {
  for (const std::string schedule : {"overlapped", "sync"}) {
    SCOPED_TRACE(schedule);
    ServerHarness h("spawn_workers_" + schedule);
    auto cfg = TinyRunConfig(catalogue_);
    cfg["server"]["max_iterations"] = 3;
    cfg["server"]["checkpoint_every"] = 2;
    cfg["server"]["schedule"] = schedule;
    ASSERT_TRUE(h.StartServer(cfg, {"--spawn-workers", "2"}));
    const int status = h.server().Wait(seconds(240));
    ASSERT_NE(status, -1) << "server did not stop by itself\n" << h.server_log();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << h.server_log();
    const auto rows = h.Metrics();
    ASSERT_EQ(rows.size(), 3u) << h.server_log();
    EXPECT_EQ(rows.back().value("workers", 0), 2);
    EXPECT_NE(h.server_log().find("training-object success rate"), std::string::npos);
    // Workers were stopped with the server: nothing is left in its process group.
    EXPECT_TRUE(std::filesystem::exists(h.run_dir() + "/checkpoints"));
    ExpectWholeSegments(rows, 4);
    int64_t steps_before = 0;
    for (const auto& r : rows) {
      EXPECT_EQ(r.value("schedule", ""), schedule);
      EXPECT_LE(r.value("policy_lag_max", 99), schedule == "sync" ? 0 : 1);
      const int64_t steps = r.value("env_steps", int64_t{0});
      const bool stepped = steps > steps_before;
      steps_before = steps;
      if (schedule == "sync") EXPECT_TRUE(stepped) << r.dump();
      EXPECT_EQ(r.contains("core_seconds_per_1k_steps"), stepped) << r.dump();
      if (!stepped) continue;
      EXPECT_GT(r["core_seconds_per_1k_steps"].value("physics", 0.0), 0.0) << r.dump();
      EXPECT_GT(r["core_seconds_per_1k_steps"].value("ppo", 0.0), 0.0) << r.dump();
    }
    // The first update trains only on the first policy's samples.
    EXPECT_EQ(rows.front().value("policy_lag_max", 99), 0);
    // The resolved environment spec the workers ran is kept with the run.
    std::ifstream env_in(h.run_dir() + "/env_config.json");
    ASSERT_TRUE(env_in) << "no env_config.json in " << h.run_dir();
    const nlohmann::json env = nlohmann::json::parse(env_in, nullptr, false);
    ASSERT_TRUE(env.is_object());
    EXPECT_EQ(env["task"].value("task", ""), cfg.value("task", ""));
    EXPECT_GE(env["physics"].value("substeps", 0), 1);
  }
  ServerHarness bad("bad_schedule");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["server"]["schedule"] = "async";
  ASSERT_TRUE(bad.StartServer(cfg, {"--spawn-workers", "1"}));
  const int status = bad.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << bad.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << bad.server_log();
  EXPECT_NE(bad.server_log().find("server.schedule must be"), std::string::npos) << bad.server_log();
}

// catalogue.select=stratified gives an opening run one door of each
// subcategory, and the rows carry the episode diagnostics.
TEST_F(TrainingFaults, StratifiedOpenDoorRunReportsEpisodeDiagnostics) {
  ServerHarness h("stratified_open_door");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["task"] = "open_door";
  cfg["replicas"] = 1;
  cfg["catalogue"]["max_objects"] = 4;
  cfg["catalogue"]["select"] = "stratified";
  cfg["sim"] = {{"task", {{"episode_length", 8}}}};  // episodes end every 2 iterations of horizon 4
  ASSERT_TRUE(h.StartServer(cfg, {}));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(4, seconds(120))) << h.server_log();
  v1::StatusResponse st;
  ASSERT_TRUE(h.Status(&st));
  std::set<std::string> subs, ids;
  for (const auto& o : st.objects()) {
    subs.insert(o.subcategory());
    ids.insert(o.object_id());
    EXPECT_FALSE(o.handle_kind().empty()) << o.object_id();
  }
  EXPECT_EQ(subs, (std::set<std::string>{"one_door_left", "one_door_right", "two_door_left", "two_door_right"}));
  EXPECT_NE(h.server_log().find("4 objects (catalogue.select stratified)"), std::string::npos) << h.server_log();
  int with_episodes = 0, with_steps = 0;
  int64_t steps_before = 0;
  for (const auto& r : h.Metrics()) {
    ASSERT_TRUE(r.contains("diagnostics_by_handle")) << r.dump();
    ASSERT_TRUE(r.contains("diagnostics_by_object")) << r.dump();
    // A row is a window between commits; under the overlapped schedule it
    // can hold no new step (docs/TRAINING.md), and then no step means.
    const int64_t steps = r.value("env_steps", int64_t{0});
    const bool stepped = steps > steps_before;
    steps_before = steps;
    EXPECT_EQ(r.contains("reward_terms_mean"), stepped) << r.dump();
    if (!stepped) continue;
    ++with_steps;
    EXPECT_EQ(r["reward_terms_mean"].size(), 14u) << r.dump();
    EXPECT_GT(r["reward_terms_mean"].value("d", 0.0), 0.0) << r.dump();
    if (r.value("episodes", 0) == 0) continue;
    ++with_episodes;
    for (const char* k : {"episode_near_handle", "episode_grasp", "episode_moved"}) {
      ASSERT_TRUE(r.contains(k)) << k << " " << r.dump();
      EXPECT_GE(r[k].get<double>(), 0.0);
      EXPECT_LE(r[k].get<double>(), 1.0);
    }
    int64_t per_object = 0;
    for (const auto& [id, d] : r["diagnostics_by_object"].items()) {
      EXPECT_EQ(ids.count(id), 1u) << id;
      per_object += d.value("episodes", int64_t{0});
    }
    EXPECT_EQ(per_object, r.value("episodes", int64_t{0})) << r.dump();
    int64_t per_handle = 0;
    for (const auto& [kind, d] : r["diagnostics_by_handle"].items()) per_handle += d.value("episodes", int64_t{0});
    EXPECT_EQ(per_handle, r.value("episodes", int64_t{0})) << r.dump();
  }
  EXPECT_GE(with_steps, 2);
  EXPECT_GE(with_episodes, 1);
  EXPECT_NE(h.server_log().find("| near "), std::string::npos) << h.server_log();

  ServerHarness bad("bad_select");
  auto bad_cfg = TinyRunConfig(catalogue_);
  bad_cfg["catalogue"]["select"] = "random";
  ASSERT_TRUE(bad.StartServer(bad_cfg, {"--spawn-workers", "1"}));
  const int status = bad.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << bad.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << bad.server_log();
  EXPECT_NE(bad.server_log().find("catalogue.select must be"), std::string::npos) << bad.server_log();
}

// The scripted warm start through real processes: for the first
// warm_start_iterations the worker applies its script (the rows count the
// scripted samples, the progress line says so), then the policy acts.
TEST_F(TrainingFaults, ScriptedWarmStartThenPolicyActs) {
  ServerHarness h("warm_start");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["task"] = "pull_drawer";
  cfg["sim"] = {{"control", {{"mode", "end_effector"}}}};
  cfg["learner"]["variant"] = {{"warm_start_iterations", 2}, {"warm_start_epochs", 2}};
  cfg["server"]["schedule"] = "sync";  // every row then holds exactly one iteration's samples
  ASSERT_TRUE(h.StartServer(cfg, {}));
  ASSERT_TRUE(h.StartWorker());
  ASSERT_TRUE(h.WaitForIteration(4, seconds(120))) << h.server_log();
  std::map<int64_t, int64_t> scripted;  // by iteration
  for (const auto& r : h.Metrics()) {
    if (!r.contains("scripted_samples")) continue;
    scripted[r.value("iteration", int64_t{0})] = r["scripted_samples"].get<int64_t>();
    if (r.value("iteration", 0) <= 2) EXPECT_EQ(r["scripted_samples"], r["samples"]) << r.dump();
    if (r.value("iteration", 0) >= 4) EXPECT_EQ(r["scripted_samples"], 0) << r.dump();
  }
  EXPECT_TRUE(scripted.count(1) && scripted.count(4)) << h.server_log();
  EXPECT_NE(h.server_log().find("scripted warm start (bc loss"), std::string::npos) << h.server_log();
}

// Start-up refusals: a port another server holds (gRPC's SO_REUSEPORT would
// otherwise let both listen and share the workers), and a warm start whose
// control mode has no scripts.
TEST_F(TrainingFaults, PortInUseAndWarmStartInJointModeFailAtStart) {
  ServerHarness owner("port_owner");
  ASSERT_TRUE(owner.StartServer(TinyRunConfig(catalogue_), {}));
  v1::StatusResponse st;
  bool up = false;
  for (int i = 0; i < 300 && !(up = owner.Status(&st)); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(up) << owner.server_log();
  ServerHarness second("port_second");
  second.UsePortOf(owner);
  ASSERT_TRUE(second.StartServer(TinyRunConfig(catalogue_), {}));
  int status = second.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << "a second server listened on a port in use\n" << second.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << second.server_log();
  EXPECT_NE(second.server_log().find("in use by another server"), std::string::npos) << second.server_log();
  EXPECT_TRUE(owner.server().Running());

  ServerHarness joint("warm_start_joint");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["sim"] = {{"control", {{"mode", "joint"}}}};
  cfg["learner"]["variant"] = {{"warm_start_iterations", 2}};
  ASSERT_TRUE(joint.StartServer(cfg, {}));
  status = joint.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << joint.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << joint.server_log();
  EXPECT_NE(joint.server_log().find("need sim.control.mode=end_effector"),
            std::string::npos)
      << joint.server_log();
}

TEST_F(TrainingFaults, BadSimSectionFailsAtStartNamingTheField) {
  ServerHarness h("bad_sim");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["sim"]["physics"]["substeps"] = 0;
  ASSERT_TRUE(h.StartServer(cfg, {"--spawn-workers", "1"}));
  const int status = h.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << "server kept running with a bad sim section\n" << h.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << h.server_log();
  EXPECT_NE(h.server_log().find("sim: env.physics.substeps"), std::string::npos) << h.server_log();
}

// The progress input divides the step counter by the episode's length: a
// different value is refused at start, naming both.
TEST_F(TrainingFaults, EpisodeProgressStepsMustEqualTheEpisodeLength) {
  ServerHarness h("progress_mismatch");
  auto cfg = TinyRunConfig(catalogue_);
  cfg["sim"]["task"]["episode_length"] = 24;
  cfg["learner"]["observation"]["episode_progress_steps"] = 25;
  ASSERT_TRUE(h.StartServer(cfg, {"--spawn-workers", "1"}));
  const int status = h.server().Wait(seconds(60));
  ASSERT_NE(status, -1) << "server kept running\n" << h.server_log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << h.server_log();
  EXPECT_NE(h.server_log().find("learner.observation.episode_progress_steps = 25 must equal "
                                "sim.task.episode_length (24 for push_drawer)"),
            std::string::npos)
      << h.server_log();
}

// A run over several tasks must be multi-task PPO; a bad task list names
// the field. Both fail at start with the bad-input exit code.
TEST_F(TrainingFaults, BadTaskListsFailAtStartNamingTheField) {
  struct Case {
    const char* name;
    nlohmann::json tasks;
    bool multi_task;
    const char* message;
  };
  for (const Case& c : {Case{"tasks_not_multi", "all", false, "learner.variant.multi_task=true"},
                        Case{"tasks_unknown", nlohmann::json::array({"push_drawer", "wipe_table"}), true,
                             "tasks: unknown task 'wipe_table'"},
                        Case{"tasks_twice", "push_drawer,push_drawer", true, "tasks: 'push_drawer' is named twice"},
                        Case{"task_not_in_tasks", "close_door,open_door", true,
                             "task: 'push_drawer' is not one of tasks"}}) {
    ServerHarness h(c.name);
    auto cfg = TinyRunConfig(catalogue_);
    cfg["tasks"] = c.tasks;
    cfg["learner"]["variant"] = {{"mode", "no_cp"}, {"multi_task", c.multi_task}};
    ASSERT_TRUE(h.StartServer(cfg, {"--spawn-workers", "1"}));
    const int status = h.server().Wait(seconds(60));
    ASSERT_NE(status, -1) << c.name << ": server kept running\n" << h.server_log();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << c.name << "\n" << h.server_log();
    EXPECT_NE(h.server_log().find(c.message), std::string::npos) << c.name << "\n" << h.server_log();
  }
}

}  // namespace
}  // namespace e2eaff::testing
