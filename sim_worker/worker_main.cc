// sim_worker: a stateless simulation worker. Joins the server, fetches the
// object assets it lacks, steps its environments and streams the results.
//
//   sim_worker --server HOST:PORT [--token-file F] [--tls-ca F] [--threads T]
//              [--max-envs E] [--cache-dir DIR] [--name NAME]
#include <signal.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cstdlib>
#include <iostream>
#include <thread>

#include <CLI/CLI.hpp>

#include "e2eaff/version.h"
#include "platform/mutex_checks.h"
#include "platform/openblas_core.h"
#include "rpc/credentials.h"
#include "rpc/stop_signals.h"
#include "sim_worker/sim_env_runner.h"
#include "sim_worker/worker_client.h"

namespace {

std::string DefaultCacheDir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x != nullptr && *x) {
    return std::string(x) + "/e2eaff/assets";
  }
  if (const char* h = std::getenv("HOME"); h != nullptr && *h) {
    return std::string(h) + "/.cache/e2eaff/assets";
  }
  return "/tmp/e2eaff-assets";
}

}  // namespace

int main(int argc, char** argv) {
  // First: it may re-execute the program so OpenBLAS (Simbody's LAPACK) loads
  // with a kernel family this CPU runs (platform/openblas_core.h).
  e2eaff::platform::EnsureOpenblasCoretype(argv);
  e2eaff::platform::ConfigureAbslDeadlockDetection();  // platform/mutex_checks.h
  CLI::App app{"e2eaff simulation worker: physics only, no learning state"};
  e2eaff::sim::WorkerOptions opts;
  std::string token_file;
  opts.cache_dir = DefaultCacheDir();
  char host[256] = {0};
  gethostname(host, sizeof(host) - 1);
  opts.name = std::string("sim_worker@") + host + ":" + std::to_string(getpid());
  app.add_option("--server", opts.server_address, "server address HOST:PORT")
      ->capture_default_str();
  app.add_option("--token-file", token_file, "file holding the bearer token");
  app.add_option("--tls-ca", opts.tls.ca_file, "PEM CA to verify the server (enables TLS)");
  app.add_option("--tls-target-name", opts.tls.tls_target_name,
                 "name expected in the server certificate (default: the host)");
  app.add_option("--threads", opts.threads, "physics threads")->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--max-envs", opts.max_envs, "most environments this worker takes")
      ->check(CLI::Range(1, 1024))->capture_default_str();
  app.add_option("--cache-dir", opts.cache_dir, "asset cache directory")->capture_default_str();
  app.add_option("--name", opts.name, "name shown in server logs and status");
  e2eaff::sim::EpisodeRecording recording;
  app.add_option("--record-episodes", recording.dir,
                 "write each finished episode as episode JSON into DIR (render: e2eaff-sim render)");
  app.add_option("--record-limit", recording.limit, "most episodes --record-episodes writes")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  int parent_pid = 0;
  app.add_option("--parent-pid", parent_pid,
                 "exit when this process (the supervising server) goes away");
  app.set_version_flag("--version", std::string("sim_worker ") + E2EAFF_VERSION + "\n" +
                                        e2eaff::platform::OpenblasCoreReport());
  CLI11_PARSE(app, argc, argv);
  if (parent_pid > 0) {
    // A server killed with SIGKILL cannot stop its spawned workers: let the
    // kernel send SIGTERM (handled below like any shutdown) when it dies.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent_pid) return 0;  // already orphaned
  }

  if (!token_file.empty()) {
    auto token = e2eaff::rpc::ReadTokenFile(token_file);
    if (!token.ok()) {
      std::cerr << "sim_worker: " << token.status().message() << "\n";
      return 2;
    }
    opts.token = *token;
  }

  // Signals are handled by a thread that waits for them, so the shutdown path
  // can take locks and cancel the live RPC.
  e2eaff::rpc::InstallStopSignalHandlers();
  auto runner = e2eaff::sim::MakeSimEnvRunner(opts.threads, recording);
  e2eaff::sim::WorkerClient client(opts, runner.get());
  std::thread watcher([&] {
    const int sig = e2eaff::rpc::WaitForStopSignal();
    std::cerr << "[" << opts.name << "] signal " << sig << ": shutting down\n";
    client.Shutdown();
  });
  watcher.detach();
  absl::Status st = client.Run();
  if (!st.ok()) {
    std::cerr << "sim_worker: " << st << "\n";
    return 1;
  }
  return 0;
}
