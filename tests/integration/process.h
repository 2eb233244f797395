// Test helpers to run the real executables as child processes.
//
// Contract: Process::Start spawns argv with stdout+stderr appended to
// `log_path`, in its own process group; the destructor SIGKILLs the group and
// reaps it, so a failing test leaves nothing running. FreePort returns a TCP
// port on 127.0.0.1 that was free a moment ago.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace e2eaff::testing {

class Process {
 public:
  Process() = default;
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  Process(Process&& other) noexcept;
  Process& operator=(Process&& other) noexcept;

  bool Start(const std::vector<std::string>& argv, const std::string& log_path);
  void Signal(int sig);
  // Waits for exit; returns the wait status or -1 on timeout (or when never
  // started). After Running() has seen the exit, Wait returns that status.
  int Wait(std::chrono::milliseconds timeout);
  bool Running();
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = 0;
  int reaped_status_ = -1;  // the wait status of the last exit Running() reaped
};

int FreePort();
std::string ReadFile(const std::string& path);
// $E2EAFF_TEST_TIME_SCALE (default 1; 10 in the ThreadSanitizer build, whose
// processes run 5-15x slower): WaitFor, Process::Wait, the harness's Status
// deadline and the tiny run's worker timeout are multiplied by it.
double TimeScale();
std::chrono::milliseconds Scaled(std::chrono::milliseconds t);
// Polls `pred` every 50 ms until true or timeout (scaled).
bool WaitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout);
// Path of a built executable: $E2EAFF_BINARY_DIR/<relative>.
std::string BinaryPath(const std::string& relative);
std::string SourcePath(const std::string& relative);

}  // namespace e2eaff::testing
