#include "tests/integration/server_harness.h"

#include <signal.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

#include <grpcpp/grpcpp.h>

#include "rpc/credentials.h"

namespace e2eaff::testing {

namespace fs = std::filesystem;

namespace {
std::string TestTmp() {
  const char* t = std::getenv("TEST_TMPDIR");
  std::string base = t ? t : "/tmp";
  return base + "/e2eaff-it-" + std::to_string(getpid());
}
}  // namespace

std::string SharedCatalogueDir() {
  static std::once_flag once;
  static std::string dir = TestTmp() + "/catalogue";
  std::call_once(once, [] {
    fs::create_directories(TestTmp());
    const std::string cmd = BinaryPath("cli/e2eaffctl") + " dataset generate --out " + dir +
                            " > " + TestTmp() + "/generate.log 2>&1";
    if (std::system(cmd.c_str()) != 0) dir.clear();
  });
  return dir;
}

nlohmann::json TinyRunConfig(const std::string& catalogue_dir) {
  // Small but real: the method's networks shrunk (PointNet++ with 4 SA and 4
  // FP levels, PointNet actor-critic), 256 + 64 points per observation.
  nlohmann::json learner = {
      {"observation", {{"object_points", 256}, {"finger_points", 32}}},
      {"contact_predictor",
       {{"sa",
         {{{"npoint", 128}, {"radius", 0.1}, {"k", 16}, {"mlp", {16, 16, 32}}},
          {{"npoint", 32}, {"radius", 0.2}, {"k", 16}, {"mlp", {32, 32, 64}}},
          {{"npoint", 16}, {"radius", 0.4}, {"k", 16}, {"mlp", {64, 64, 128}}},
          {{"npoint", 8}, {"radius", 0.8}, {"k", 8}, {"mlp", {128, 128, 256}}}}},
        {"fp", {{128, 128}, {128, 128}, {128, 64}, {64, 64, 64}}},
        {"head_width", 64}}},
      {"actor_critic",
       {{"point_mlp", {64, 64}}, {"pool_max_channels", 32}, {"global_mlp", {64, 64}},
        {"head_mlp", {128, 128, 64}}}},
      {"ppo", {{"horizon", 4}, {"minibatches", 2}, {"epochs", 1}}},
      {"cp_training", {{"minibatch_objects", 2}}},
  };
  nlohmann::json c = {
      {"task", "push_drawer"},
      {"seed", 7},
      {"replicas", 2},
      {"catalogue", {{"dir", catalogue_dir}, {"split", "train"}, {"max_objects", 2}}},
      {"clouds", {{"samples_per_part", 16384}, {"fps_points", 4096}, {"num_points", 1024}}},
      {"server",
       {{"checkpoint_every", 1},
        {"keep_checkpoints", 2},
        {"worker_timeout_s", 5 * TimeScale()},
        {"start_grace_s", 1},
        {"envs_per_worker", 8},
        {"learner_threads", 1},
        {"max_batch_delay_ms", 5}}},
      {"learner", learner},
  };
  return c;
}

ServerHarness::ServerHarness(std::string name) : name_(std::move(name)) {
  run_dir_ = TestTmp() + "/" + name_;
  fs::remove_all(run_dir_);
  fs::create_directories(run_dir_);
  port_ = FreePort();
}

ServerHarness::~ServerHarness() {
  for (auto& w : workers_) w->Signal(SIGKILL);
  server_.Signal(SIGKILL);
}

bool ServerHarness::StartServer(const nlohmann::json& config, const std::vector<std::string>& extra) {
  if (server_args_.empty()) {
    const std::string cfg_path = run_dir_ + "/test-config.json";
    std::ofstream(cfg_path) << config.dump(2);
    server_args_ = {BinaryPath("server/e2eaff-server"), "--config", cfg_path, "--run-dir", run_dir_,
                    "--listen", address()};
    if (!token_file.empty()) {
      server_args_.push_back("--token-file");
      server_args_.push_back(token_file);
    }
    for (const auto& e : extra) server_args_.push_back(e);
  }
  ++server_starts_;
  return server_.Start(server_args_, run_dir_ + "/server.log");
}

bool ServerHarness::StartWorker(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {BinaryPath("sim_worker/sim_worker"), "--server", address(),
                                   "--cache-dir", run_dir_ + "/cache-" + std::to_string(workers_.size()),
                                   "--name", "test-worker-" + std::to_string(workers_.size()),
                                   "--max-envs", "8"};
  if (!token_file.empty()) {
    args.push_back("--token-file");
    args.push_back(token_file);
  }
  for (const auto& e : extra) args.push_back(e);
  auto p = std::make_unique<Process>();
  const std::string log = run_dir_ + "/worker-" + std::to_string(workers_.size()) + ".log";
  if (!p->Start(args, log)) return false;
  workers_.push_back(std::move(p));
  return true;
}

void ServerHarness::KillServer(int sig) {
  server_.Signal(sig);
  server_.Wait(std::chrono::seconds(30));
}

bool ServerHarness::Status(v1::StatusResponse* out, const std::string& token_in) {
  std::string token = token_in;
  if (token.empty() && !token_file.empty()) token = ReadFile(token_file).substr(0, ReadFile(token_file).find('\n'));
  auto channel = grpc::CreateChannel(address(), grpc::InsecureChannelCredentials());
  auto stub = v1::Admin::NewStub(channel);
  grpc::ClientContext ctx;
  rpc::AttachToken(ctx, token);
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(std::chrono::seconds(2)));
  return stub->Status(&ctx, v1::StatusRequest(), out).ok();
}

bool ServerHarness::WaitForIteration(int64_t iteration, std::chrono::milliseconds timeout) {
  // A server this harness started that has exited will not get there: stop
  // at once (the timeout is scaled 10x under TSan) and show why.
  bool exited = false;
  const bool reached = WaitFor(
      [&] {
        v1::StatusResponse s;
        if (Status(&s) && s.iteration() >= iteration) return true;
        exited = server_starts_ > 0 && !server_.Running();
        return exited;
      },
      timeout);
  if (exited) {
    const std::string log = server_log();
    std::fprintf(stderr, "server exited while the test waited for iteration %lld; the end of %s/server.log:\n%s\n",
                 static_cast<long long>(iteration), run_dir_.c_str(),
                 log.substr(log.size() > 2000 ? log.size() - 2000 : 0).c_str());
    return false;
  }
  return reached;
}

std::vector<nlohmann::json> ServerHarness::Metrics() const {
  std::vector<nlohmann::json> rows;
  std::ifstream in(run_dir_ + "/metrics.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_discarded()) rows.push_back(j);
  }
  return rows;
}

std::string ServerHarness::server_log() const { return ReadFile(run_dir_ + "/server.log"); }

}  // namespace e2eaff::testing
