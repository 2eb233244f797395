// The worker's network loop: join the server (retrying with backoff), fetch
// assets, run the assignment's environments through an EnvRunner, stream.
//
// Contract: Run() returns only after Shutdown() (e.g. from SIGTERM) — a broken
// stream, a server restart or a Stop message make it re-join by itself, with
// exponential backoff (initial_backoff doubling to max_backoff, reset after a
// successful join). Shutdown() is async-signal-unsafe; call it from a normal
// thread (the executable uses a signal-watching thread). Everything the worker
// holds is disposable: it keeps no learning state.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "rpc/credentials.h"
#include "sim_worker/asset_cache.h"
#include "sim_worker/env_runner.h"

namespace e2eaff::sim {

struct WorkerOptions {
  std::string server_address = "127.0.0.1:50051";
  std::string token;
  rpc::ClientTls tls;
  std::string name = "sim_worker";
  std::string cache_dir;
  int max_envs = 64;
  int threads = 1;
  std::chrono::milliseconds initial_backoff{250};
  std::chrono::milliseconds max_backoff{5000};
  int max_sessions = 0;  // 0 = forever; tests use small numbers
};

class WorkerClient {
 public:
  WorkerClient(WorkerOptions options, EnvRunner* runner);
  absl::Status Run();
  void Shutdown();

  int64_t sessions() const { return sessions_.load(); }
  int64_t steps_sent() const { return steps_sent_.load(); }

 private:
  // One join + stream session; returns why it ended.
  absl::Status Session(v1::Learner::Stub& stub);

  WorkerOptions options_;
  EnvRunner* runner_;
  AssetCache cache_;
  std::atomic<bool> shutdown_{false};
  std::mutex ctx_mu_;
  grpc::ClientContext* live_ctx_ = nullptr;
  std::atomic<int64_t> sessions_{0};
  std::atomic<int64_t> steps_sent_{0};
};

}  // namespace e2eaff::sim
