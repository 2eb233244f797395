// Launches and supervises N local child processes (the sim_worker fleet of
// `e2eaff-server --spawn-workers N`).
//
// Contract: Start() spawns every child; a monitor thread restarts a child that
// exits (for any reason) after an exponential backoff (initial_backoff, doubled
// per quick failure up to max_backoff; reset once a child has lived longer
// than healthy_after). Stop() sends SIGTERM to all children, waits up to
// stop_grace, then SIGKILLs the rest and reaps them; it is idempotent and is
// called by the destructor. Children are put in their own process group so a
// terminal's Ctrl-C reaches the server only; the server decides how to stop
// them. Thread-safe.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"

namespace e2eaff::server {

struct SupervisorOptions {
  std::chrono::milliseconds initial_backoff{500};
  std::chrono::milliseconds max_backoff{30000};
  std::chrono::milliseconds healthy_after{60000};
  std::chrono::milliseconds stop_grace{5000};
};

class WorkerSupervisor {
 public:
  // `argv_for(i)` gives the command line of child i (argv[0] = executable path).
  WorkerSupervisor(std::vector<std::vector<std::string>> argvs,
                   SupervisorOptions options = {});
  ~WorkerSupervisor();
  WorkerSupervisor(const WorkerSupervisor&) = delete;
  WorkerSupervisor& operator=(const WorkerSupervisor&) = delete;

  // Fails if an executable does not exist or is not executable.
  absl::Status Start();
  void Stop();

  // Pids of the children now running (0 for a child waiting to restart).
  std::vector<pid_t> Pids() const;
  int Restarts() const { return restarts_.load(); }

 private:
  struct Child {
    std::vector<std::string> argv;
    pid_t pid = 0;
    std::chrono::steady_clock::time_point started;
    std::chrono::steady_clock::time_point restart_at;
    std::chrono::milliseconds backoff{0};
  };
  absl::Status Spawn(Child& child);
  void MonitorLoop();

  SupervisorOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Child> children_;
  bool stopping_ = false;
  bool started_ = false;
  std::atomic<int> restarts_{0};
  std::thread monitor_;
};

}  // namespace e2eaff::server
