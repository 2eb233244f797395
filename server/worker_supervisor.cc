#include "server/worker_supervisor.h"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>

#include "absl/strings/str_cat.h"

extern char** environ;

namespace e2eaff::server {

WorkerSupervisor::WorkerSupervisor(std::vector<std::vector<std::string>> argvs,
                                   SupervisorOptions options)
    : options_(options) {
  for (auto& argv : argvs) {
    Child c;
    c.argv = std::move(argv);
    children_.push_back(std::move(c));
  }
}

WorkerSupervisor::~WorkerSupervisor() { Stop(); }

absl::Status WorkerSupervisor::Spawn(Child& child) {
  std::vector<char*> args;
  for (auto& a : child.argv) args.push_back(a.data());
  args.push_back(nullptr);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  pid_t pid = 0;
  int rc = posix_spawn(&pid, args[0], nullptr, &attr, args.data(), environ);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    return absl::InternalError(absl::StrCat("cannot start worker '",
                                            child.argv[0], "': ", std::strerror(rc)));
  }
  child.pid = pid;
  child.started = std::chrono::steady_clock::now();
  return absl::OkStatus();
}

absl::Status WorkerSupervisor::Start() {
  std::lock_guard<std::mutex> lock(mu_);
  if (started_) return absl::FailedPreconditionError("supervisor already started");
  for (auto& c : children_) {
    if (c.argv.empty()) return absl::InvalidArgumentError("worker command line is empty");
    if (access(c.argv[0].c_str(), X_OK) != 0) {
      return absl::NotFoundError(absl::StrCat("worker executable '", c.argv[0],
                                              "' is missing or not executable"));
    }
  }
  for (auto& c : children_) {
    if (auto st = Spawn(c); !st.ok()) return st;
  }
  started_ = true;
  monitor_ = std::thread([this] { MonitorLoop(); });
  return absl::OkStatus();
}

void WorkerSupervisor::MonitorLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    auto now = std::chrono::steady_clock::now();
    for (size_t i = 0; i < children_.size(); ++i) {
      Child& c = children_[i];
      if (c.pid > 0) {
        int status = 0;
        pid_t r = waitpid(c.pid, &status, WNOHANG);
        if (r == c.pid) {
          auto lived = now - c.started;
          if (lived > options_.healthy_after || c.backoff.count() == 0) {
            c.backoff = options_.initial_backoff;
          } else {
            c.backoff = std::min(c.backoff * 2, options_.max_backoff);
          }
          std::cerr << "[supervisor] worker " << i << " (pid " << c.pid << ") "
                    << (WIFSIGNALED(status)
                            ? absl::StrCat("killed by signal ", WTERMSIG(status))
                            : absl::StrCat("exited with ", WEXITSTATUS(status)))
                    << "; restarting in " << c.backoff.count() << " ms\n";
          c.pid = 0;
          c.restart_at = now + c.backoff;
        }
      } else if (now >= c.restart_at) {
        if (auto st = Spawn(c); st.ok()) {
          restarts_.fetch_add(1);
        } else {
          std::cerr << "[supervisor] " << st.message() << "\n";
          c.backoff = std::min(std::max(c.backoff * 2, options_.initial_backoff),
                               options_.max_backoff);
          c.restart_at = now + c.backoff;
        }
      }
    }
    cv_.wait_for(lock, std::chrono::milliseconds(100));
  }
}

void WorkerSupervisor::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!started_ || stopping_) {
      stopping_ = true;
      return;
    }
    stopping_ = true;
  }
  cv_.notify_all();
  if (monitor_.joinable()) monitor_.join();
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& c : children_) {
    if (c.pid > 0) kill(c.pid, SIGTERM);
  }
  auto deadline = std::chrono::steady_clock::now() + options_.stop_grace;
  for (auto& c : children_) {
    while (c.pid > 0) {
      int status = 0;
      pid_t r = waitpid(c.pid, &status, WNOHANG);
      if (r == c.pid || (r < 0 && errno == ECHILD)) {
        c.pid = 0;
        break;
      }
      if (std::chrono::steady_clock::now() > deadline) {
        kill(c.pid, SIGKILL);
        waitpid(c.pid, &status, 0);
        c.pid = 0;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}

std::vector<pid_t> WorkerSupervisor::Pids() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<pid_t> out;
  for (const auto& c : children_) out.push_back(c.pid);
  return out;
}

}  // namespace e2eaff::server
