#include "platform/exit_status.h"

#include <signal.h>
#include <string.h>
#include <sys/wait.h>

#include "absl/strings/str_cat.h"

namespace e2eaff::platform {

namespace {

std::string DescribeSignal(int sig) {
  const char* name = sigabbrev_np(sig);
  std::string out = absl::StrCat("was killed by ", name ? absl::StrCat("SIG", name) : absl::StrCat("signal ", sig));
  const char* why = nullptr;
  switch (sig) {
    case SIGILL: why = "illegal instruction: a CPU feature the binary or OPENBLAS_CORETYPE needs is missing"; break;
    case SIGSEGV: why = "segmentation fault"; break;
    case SIGBUS: why = "bus error"; break;
    case SIGFPE: why = "arithmetic exception"; break;
    case SIGABRT: why = "aborted"; break;
    case SIGKILL: why = "killed: out of memory or stopped by force"; break;
    case SIGTERM: why = "asked to terminate"; break;
    case SIGINT: why = "interrupted"; break;
    default: break;
  }
  if (why != nullptr) absl::StrAppend(&out, " (", why, ")");
  return out;
}

}  // namespace

std::string DescribeWaitStatus(int status) {
  if (WIFSIGNALED(status)) return DescribeSignal(WTERMSIG(status));
  if (WIFEXITED(status)) return absl::StrCat("exited with code ", WEXITSTATUS(status));
  return absl::StrCat("ended with wait status ", status);
}

std::string DescribeExitCode(int code) {
  if (code > 128 && code < 128 + NSIG) return DescribeSignal(code - 128);
  return absl::StrCat("exited with code ", code);
}

}  // namespace e2eaff::platform
