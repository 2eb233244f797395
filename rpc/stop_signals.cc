#include "rpc/stop_signals.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>

namespace e2eaff::rpc {

namespace {
int g_pipe[2] = {-1, -1};

void OnSignal(int sig) {
  const unsigned char b = static_cast<unsigned char>(sig);
  const int saved = errno;
  (void)!write(g_pipe[1], &b, 1);
  errno = saved;
}
}  // namespace

void InstallStopSignalHandlers() {
  if (g_pipe[0] >= 0) return;
  if (pipe(g_pipe) != 0) return;
  fcntl(g_pipe[1], F_SETFL, O_NONBLOCK);
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

int WaitForStopSignal() {
  unsigned char b = 0;
  while (true) {
    const ssize_t n = read(g_pipe[0], &b, 1);
    if (n == 1) return b;
    if (n < 0 && errno == EINTR) continue;
    return 0;
  }
}

void WakeStopSignalWaiter() {
  const unsigned char b = 0;
  (void)!write(g_pipe[1], &b, 1);
}

}  // namespace e2eaff::rpc
