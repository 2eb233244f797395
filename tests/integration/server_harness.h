// A running e2eaff system for integration tests: a catalogue shared by the
// test binary, a run directory per test, the real e2eaff-server and
// sim_worker executables as child processes, and a gRPC Admin client.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "e2eaff/v1/admin.grpc.pb.h"
#include "tests/integration/process.h"

namespace e2eaff::testing {

// A small run configuration: 2 drawer objects x 2 replicas, small clouds and
// networks, short horizon, fast worker timeout. Tests adjust it.
nlohmann::json TinyRunConfig(const std::string& catalogue_dir);

// The test binary's catalogue (generated once, reused by every test).
std::string SharedCatalogueDir();

class ServerHarness {
 public:
  explicit ServerHarness(std::string name);  // run dir under the test tmpdir
  ~ServerHarness();

  // Writes config.json and starts e2eaff-server with `extra` flags.
  bool StartServer(const nlohmann::json& config, const std::vector<std::string>& extra = {});
  bool StartWorker(const std::vector<std::string>& extra = {});
  void KillServer(int sig);
  Process& worker(size_t i) { return *workers_[i]; }
  Process& server() { return server_; }

  // Admin.Status; false when the server does not answer.
  bool Status(v1::StatusResponse* out, const std::string& token = "");
  // Waits until Status reports at least `iteration` iterations.
  bool WaitForIteration(int64_t iteration, std::chrono::milliseconds timeout);
  std::vector<nlohmann::json> Metrics() const;  // metrics.jsonl rows

  int port() const { return port_; }
  // Listen on another harness's port (before StartServer): a port in use.
  void UsePortOf(const ServerHarness& other) { port_ = other.port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  const std::string& run_dir() const { return run_dir_; }
  std::string server_log() const;
  std::string token_file;  // used for workers and Status when set

 private:
  std::string name_;
  std::string run_dir_;
  int port_ = 0;
  Process server_;
  std::vector<std::unique_ptr<Process>> workers_;
  std::vector<std::string> server_args_;
  int server_starts_ = 0;
};

}  // namespace e2eaff::testing
