// e2eaffctl status | checkpoint: operator calls to a running e2eaff-server.
#include <chrono>
#include <iostream>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "cli/command.h"
#include "e2eaff/v1/admin.grpc.pb.h"
#include "rpc/credentials.h"

namespace e2eaff::cli {

namespace {

struct ServerOptions {
  std::string address = "127.0.0.1:50051";
  std::string token_file;
  std::string tls_ca;
  double timeout_s = 10;
};

void AddServerOptions(CLI::App* cmd, ServerOptions* o) {
  cmd->add_option("--server", o->address, "server address HOST:PORT")->capture_default_str();
  cmd->add_option("--token-file", o->token_file, "file holding the bearer token");
  cmd->add_option("--tls-ca", o->tls_ca, "PEM CA to verify the server (enables TLS)");
  cmd->add_option("--timeout", o->timeout_s, "deadline in seconds")->capture_default_str();
}

// Builds the stub and a context with token and deadline; prints the error.
bool Connect(const ServerOptions& o, std::unique_ptr<v1::Admin::Stub>* stub, grpc::ClientContext* ctx) {
  auto channel = rpc::MakeChannel(o.address, {o.tls_ca, ""});
  if (!channel.ok()) {
    std::cerr << "e2eaffctl: " << channel.status().message() << "\n";
    return false;
  }
  if (!o.token_file.empty()) {
    auto token = rpc::ReadTokenFile(o.token_file);
    if (!token.ok()) {
      std::cerr << "e2eaffctl: " << token.status().message() << "\n";
      return false;
    }
    rpc::AttachToken(*ctx, *token);
  }
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<int64_t>(o.timeout_s * 1000)));
  *stub = v1::Admin::NewStub(*channel);
  return true;
}

int Report(const grpc::Status& st, const ServerOptions& o) {
  std::cerr << "e2eaffctl: " << o.address << ": " << st.error_message() << " (code "
            << st.error_code() << ")\n";
  return kExitFailure;
}

int RunStatus(const ServerOptions& o, bool json) {
  std::unique_ptr<v1::Admin::Stub> stub;
  grpc::ClientContext ctx;
  if (!Connect(o, &stub, &ctx)) return kExitUsage;
  v1::StatusResponse s;
  grpc::Status st = stub->Status(&ctx, {}, &s);
  if (!st.ok()) return Report(st, o);
  if (json) {
    nlohmann::json j = {{"task", v1::Task_Name(s.task())}, {"mode", s.mode()},
                        {"iteration", s.iteration()}, {"env_steps", s.env_steps()},
                        {"policy_version", s.policy_version()}, {"model_version", s.model_version()},
                        {"mean_success_train", s.mean_success_train()}, {"run_dir", s.run_dir()},
                        {"uptime_seconds", s.uptime_seconds()}, {"last_checkpoint", s.last_checkpoint()}};
    j["workers"] = nlohmann::json::array();
    for (const auto& w : s.workers()) {
      j["workers"].push_back({{"id", w.worker_id()}, {"name", w.worker_name()}, {"host", w.hostname()},
                              {"slots", w.slots()}, {"seconds_since_heard", w.seconds_since_heard()}});
    }
    j["objects"] = nlohmann::json::array();
    for (const auto& ob : s.objects()) {
      j["objects"].push_back({{"id", ob.object_id()}, {"split", ob.split()}, {"subcategory", ob.subcategory()},
                              {"handle_kind", ob.handle_kind()}, {"success_rate", ob.success_rate()},
                              {"buffer_fill", ob.buffer_fill()}, {"buffer_capacity", ob.buffer_capacity()}});
    }
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
  std::cout << absl::StrFormat("task %s (%s) | iteration %d | %d env steps | policy v%d | CP v%d\n",
                               v1::Task_Name(s.task()), s.mode(), s.iteration(), s.env_steps(),
                               s.policy_version(), s.model_version());
  std::cout << absl::StrFormat("mean training success %.3f | up %.0f s | run dir %s\n",
                               s.mean_success_train(), s.uptime_seconds(), s.run_dir());
  if (!s.last_checkpoint().empty()) std::cout << "last checkpoint " << s.last_checkpoint() << "\n";
  std::cout << s.workers_size() << " workers\n";
  for (const auto& w : s.workers()) {
    std::cout << absl::StrFormat("  %-6s %-28s %-16s %3d envs  heard %.1f s ago\n", w.worker_id(),
                                 w.worker_name(), w.hostname(), w.slots(), w.seconds_since_heard());
  }
  std::cout << s.objects_size() << " objects\n";
  for (const auto& ob : s.objects()) {
    std::cout << absl::StrFormat("  %-28s %-5s %-16s %-5s success %.3f  buffer %d/%d\n", ob.object_id(), ob.split(),
                                 ob.subcategory(), ob.handle_kind(), ob.success_rate(), ob.buffer_fill(),
                                 ob.buffer_capacity());
  }
  return kExitOk;
}

int RunCheckpoint(const ServerOptions& o) {
  std::unique_ptr<v1::Admin::Stub> stub;
  grpc::ClientContext ctx;
  if (!Connect(o, &stub, &ctx)) return kExitUsage;
  v1::CheckpointResponse r;
  grpc::Status st = stub->Checkpoint(&ctx, {}, &r);
  if (!st.ok()) return Report(st, o);
  std::cout << "checkpoint " << r.path() << " (iteration " << r.iteration() << ")\n";
  return kExitOk;
}

}  // namespace

void RegisterAdminCommands(CLI::App& app, Action* action) {
  static ServerOptions status_opts, ckpt_opts;
  static bool json = false;
  CLI::App* status = app.add_subcommand("status", "show a running server's training state");
  AddServerOptions(status, &status_opts);
  status->add_flag("--json", json, "machine-readable output");
  status->callback([action] { *action = [] { return RunStatus(status_opts, json); }; });
  CLI::App* ckpt = app.add_subcommand("checkpoint", "make a running server write a checkpoint now");
  AddServerOptions(ckpt, &ckpt_opts);
  ckpt->callback([action] { *action = [] { return RunCheckpoint(ckpt_opts); }; });
}

}  // namespace e2eaff::cli
