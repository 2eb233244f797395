#include "cli/local_runs.h"

#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <fcntl.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "e2eaff/v1/admin.grpc.pb.h"
#include "learner/checkpoint_file.h"
#include "platform/exit_status.h"
#include "rpc/credentials.h"

namespace e2eaff::cli {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string SiblingBinary(const std::string& folder, const std::string& name) {
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (const fs::path& c : {exe.parent_path() / name, exe.parent_path().parent_path() / folder / name}) {
      if (fs::exists(c)) return c.string();
    }
  }
  return name;
}

namespace {

int FreeLocalPort() {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return 0;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  int port = 0;
  socklen_t len = sizeof(a);
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
    port = ntohs(a.sin_port);
  }
  close(fd);
  return port;
}

// The running child, stopped when e2eaffctl itself gets SIGTERM / SIGHUP
// (SIGINT reaches it through the shared process group).
volatile sig_atomic_t g_child_pid = 0;

void ForwardAndExit(int sig) {
  const pid_t pid = g_child_pid;
  if (pid > 0) kill(pid, SIGTERM);
  _exit(128 + sig);
}

void InstallForwarding() {
  struct sigaction sa {};
  sa.sa_handler = ForwardAndExit;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGHUP, &sa, nullptr);
}

class Child {
 public:
  ~Child() { Stop(); }
  absl::Status Start(const std::vector<std::string>& argv, const std::string& log_path) {
    log_ = log_path;
    const pid_t pid = fork();
    if (pid < 0) return absl::InternalError("fork failed");
    if (pid == 0) {
      int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
        close(fd);
      }
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
    pid_ = pid;
    g_child_pid = pid;
    InstallForwarding();
    return absl::OkStatus();
  }
  // True once exited; *code = exit status (or 128 + signal).
  bool Exited(int* code) {
    if (pid_ <= 0) { *code = code_; return true; }
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      how_ = platform::DescribeWaitStatus(status);
      if (g_child_pid == pid_) g_child_pid = 0;
      pid_ = 0;
      *code = code_;
      return true;
    }
    return false;
  }
  bool WaitExit(double seconds, int* code) {
    const auto end = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000));
    while (Clock::now() < end) {
      if (Exited(code)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return Exited(code);
  }
  void Stop() {
    int code = 0;
    if (pid_ <= 0 || Exited(&code)) return;
    kill(pid_, SIGTERM);
    if (WaitExit(10, &code)) return;
    kill(pid_, SIGKILL);
    WaitExit(5, &code);
  }
  // "exited with code 2", "was killed by SIGILL (illegal instruction: ...)".
  const std::string& How() const { return how_; }
  std::string LogTail() const {
    std::ifstream in(log_);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string s = ss.str();
    if (s.size() > 1500) s = "..." + s.substr(s.size() - 1500);
    return s;
  }

 private:
  pid_t pid_ = 0;
  int code_ = -1;
  std::string how_ = "has not exited";
  std::string log_;
};

server::EvalResult FromResponse(const v1::EvaluateResponse& r) {
  server::EvalResult out;
  out.split = r.split();
  for (const auto& o : r.objects()) {
    server::ObjectEvalResult x;
    x.object_id = o.object_id();
    x.episodes = o.episodes();
    x.successes = o.successes();
    x.subcategory = o.subcategory();
    x.handle_kind = o.handle_kind();
    out.objects.push_back(x);
  }
  server::FinalizeEvalResult(&out);
  return out;
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> Channel(const RemoteOptions& o) {
  return rpc::MakeChannel(o.address, {o.tls_ca, ""});
}

absl::Status AttachToken(const RemoteOptions& o, grpc::ClientContext* ctx) {
  if (o.token_file.empty()) return absl::OkStatus();
  auto token = rpc::ReadTokenFile(o.token_file);
  if (!token.ok()) return token.status();
  rpc::AttachToken(*ctx, *token);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<server::EvalResult> EvaluateRemote(const RemoteOptions& remote, const std::string& checkpoint,
                                                  const std::string& split, int rounds, int replicas) {
  auto channel = Channel(remote);
  if (!channel.ok()) return channel.status();
  auto stub = v1::Admin::NewStub(*channel);
  grpc::ClientContext ctx;
  if (auto st = AttachToken(remote, &ctx); !st.ok()) return st;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::milliseconds(static_cast<int64_t>(remote.timeout_s * 1000)));
  ctx.set_wait_for_ready(true);
  v1::EvaluateRequest req;
  req.set_checkpoint(checkpoint);
  req.set_split(split);
  req.set_rounds(rounds);
  req.set_replicas(replicas);
  v1::EvaluateResponse resp;
  grpc::Status st = stub->Evaluate(&ctx, req, &resp);
  if (!st.ok()) {
    return absl::Status(static_cast<absl::StatusCode>(st.error_code()),
                        absl::StrCat(remote.address, ": Admin.Evaluate: ", st.error_message()));
  }
  server::EvalResult r = FromResponse(resp);
  r.rounds = rounds;
  r.replicas = replicas;
  r.checkpoint = checkpoint;
  return r;
}

absl::StatusOr<std::string> RecordedSimOverride(const std::string& config_path, const std::string& task,
                                                const std::string& run_task) {
  const fs::path file = fs::path(config_path).parent_path() /
                        (task == run_task ? std::string("env_config.json") : "env_config_" + task + ".json");
  if (!fs::exists(file)) return std::string();
  std::ifstream in(file);
  nlohmann::json spec = nlohmann::json::parse(in, nullptr, false);
  if (spec.is_discarded() || !spec.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(file.string(), ": not a JSON object (the run's recorded environment spec)"));
  }
  return "sim=" + spec.dump();
}

absl::StatusOr<std::string> ExtractEmbeddedRunFiles(const std::string& checkpoint, const std::string& dir) {
  auto sec = learner::ReadCheckpointFile(checkpoint);
  if (!sec.ok()) return sec.status();
  const std::map<std::string, std::string> files = learner::EmbeddedRunFiles(*sec);
  if (!files.count("config.json")) return std::string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  for (const auto& [name, text] : files) {
    std::ofstream out(fs::path(dir) / name, std::ios::binary);
    out << text;
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", (fs::path(dir) / name).string()));
  }
  std::cerr << "[eval] run configuration and environment specs embedded in " << checkpoint << " (written to " << dir
            << ")\n";
  return (fs::path(dir) / "config.json").string();
}

absl::StatusOr<server::EvalResult> RunLocalEvaluation(const LocalEvalOptions& o) {
  if (o.checkpoint.empty() == o.policy.empty()) {
    return absl::InvalidArgumentError("give exactly one of a checkpoint and a scripted policy");
  }
  if (o.config.empty()) return absl::InvalidArgumentError("no run configuration given");
  std::error_code ec;
  fs::create_directories(o.run_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", o.run_dir, ": ", ec.message()));
  const int port = FreeLocalPort();
  if (port == 0) return absl::UnavailableError("no free local port");
  const std::string address = absl::StrCat("127.0.0.1:", port);
  std::vector<std::string> argv = {o.server_binary.empty() ? SiblingBinary("server", "e2eaff-server") : o.server_binary,
                                   "--config", o.config, "--run-dir", o.run_dir, "--listen", address,
                                   "--spawn-workers", std::to_string(o.workers), "--split", o.split,
                                   "--rounds", std::to_string(o.rounds), "--replicas", std::to_string(o.replicas)};
  if (!o.checkpoint.empty()) {
    argv.insert(argv.end(), {"--evaluate", o.checkpoint});
  } else {
    argv.insert(argv.end(), {"--evaluate-policy", o.policy});
  }
  if (o.seed != 0) argv.insert(argv.end(), {"--eval-seed", std::to_string(o.seed)});
  if (!o.record_episodes.empty()) {
    argv.insert(argv.end(), {"--record-episodes", o.record_episodes, "--record-limit", std::to_string(o.record_limit)});
  }
  for (const auto& s : o.overrides) argv.insert(argv.end(), {"--set", s});
  const std::string log = (fs::path(o.run_dir) / "server.log").string();
  Child child;
  if (auto st = child.Start(argv, log); !st.ok()) return st;
  RemoteOptions remote;
  remote.address = address;
  remote.timeout_s = 2;
  const auto deadline = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(o.timeout_s * 1000));
  const std::string what = o.checkpoint.empty() ? "policy:" + o.policy : o.checkpoint;
  absl::StatusOr<server::EvalResult> result = absl::DeadlineExceededError("evaluation timed out");
  // Wait for the server to listen, then block in Admin.Evaluate until the result.
  while (Clock::now() < deadline) {
    int code = 0;
    if (child.Exited(&code)) {
      return absl::InternalError(absl::StrCat("e2eaff-server ", child.How(),
                                              " before answering; log ", log, ":\n", child.LogTail()));
    }
    remote.timeout_s = std::chrono::duration<double>(deadline - Clock::now()).count();
    auto channel = Channel(remote);
    if (!channel.ok()) return channel.status();
    if (!(*channel)->WaitForConnected(std::chrono::system_clock::now() + std::chrono::milliseconds(500))) continue;
    result = EvaluateRemote(remote, what, o.split, o.rounds, o.replicas);
    if (result.ok() || result.status().code() != absl::StatusCode::kUnavailable) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  // Shut it down (Admin.Shutdown; SIGTERM/SIGKILL if it does not exit).
  {
    auto channel = Channel(remote);
    if (channel.ok()) {
      auto stub = v1::Admin::NewStub(*channel);
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
      v1::ShutdownRequest req;
      v1::ShutdownResponse resp;
      (void)stub->Shutdown(&ctx, req, &resp);
    }
    int code = 0;
    if (!child.WaitExit(20, &code)) child.Stop();
  }
  if (!result.ok()) {
    return absl::Status(result.status().code(),
                        absl::StrCat(result.status().message(), "; log ", log, ":\n", child.LogTail()));
  }
  // The server's own JSON carries seed, wall time and steps.
  std::ifstream in(fs::path(o.run_dir) / ("eval_" + o.split + ".json"));
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_discarded()) {
    auto full = server::EvalResultFromJson(j);
    if (full.ok()) return full;
  }
  return result;
}

absl::StatusOr<std::string> NewestCheckpoint(const std::string& dir) {
  std::error_code ec;
  std::string best;
  long best_it = -1;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("ckpt-", 0) != 0 || e.path().extension() != ".e2ck") continue;
    const long it = std::strtol(n.c_str() + 5, nullptr, 10);
    if (it > best_it) {
      best_it = it;
      best = e.path().string();
    }
  }
  if (best.empty()) return absl::NotFoundError(absl::StrCat("no checkpoint in ", dir));
  return best;
}

absl::StatusOr<std::string> RunLocalTraining(const LocalTrainOptions& o) {
  std::error_code ec;
  fs::create_directories(o.run_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", o.run_dir, ": ", ec.message()));
  const int port = FreeLocalPort();
  if (port == 0) return absl::UnavailableError("no free local port");
  std::vector<std::string> argv = {o.server_binary.empty() ? SiblingBinary("server", "e2eaff-server") : o.server_binary,
                                   "--config", o.config, "--run-dir", o.run_dir, "--listen",
                                   absl::StrCat("127.0.0.1:", port), "--spawn-workers", std::to_string(o.workers)};
  for (const auto& s : o.overrides) argv.insert(argv.end(), {"--set", s});
  const std::string log = (fs::path(o.run_dir) / "server.log").string();
  Child child;
  if (auto st = child.Start(argv, log); !st.ok()) return st;
  int code = 0;
  if (!child.WaitExit(o.timeout_s, &code)) {
    child.Stop();
    return absl::DeadlineExceededError(absl::StrCat("training did not finish within ", o.timeout_s, " s; log ", log));
  }
  if (code != 0) {
    return absl::InternalError(absl::StrCat("training server ", child.How(), "; log ", log, ":\n",
                                            child.LogTail()));
  }
  return NewestCheckpoint((fs::path(o.run_dir) / "checkpoints").string());
}

absl::Status ExportPolicyLocally(const std::string& checkpoint, const std::string& out, const std::string& log) {
  std::error_code ec;
  fs::create_directories(fs::path(out).parent_path(), ec);
  Child child;
  if (auto st = child.Start({SiblingBinary("server", "e2eaff-server"), "--export-policy", checkpoint, "--out", out}, log);
      !st.ok())
    return st;
  int code = 0;
  if (!child.WaitExit(600, &code)) {
    child.Stop();
    return absl::DeadlineExceededError(absl::StrCat("the export of ", checkpoint, " did not finish in 600 s; log ", log));
  }
  if (code != 0) {
    return absl::InternalError(absl::StrCat("the export of ", checkpoint, ": e2eaff-server ", child.How(), "; log ",
                                            log, ":\n", child.LogTail()));
  }
  return absl::OkStatus();
}

}  // namespace e2eaff::cli
