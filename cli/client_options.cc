#include "cli/client_options.h"

#include "rpc/credentials.h"

namespace e2eaff::cli {

void AddClientOptions(CLI::App* cmd, ClientOptions* o) {
  cmd->add_option("--server", o->address, "server address HOST:PORT")->capture_default_str();
  cmd->add_option("--token-file", o->token_file, "file holding the bearer token");
  cmd->add_option("--tls-ca", o->tls_ca, "PEM CA to verify the server (enables TLS)");
  cmd->add_option("--tls-target-name", o->tls_target_name, "name expected in the server certificate");
  cmd->add_option("--timeout", o->timeout_s, "deadline in seconds")->capture_default_str();
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeClientChannel(const ClientOptions& o) {
  return rpc::MakeChannel(o.address, {o.tls_ca, o.tls_target_name});
}

absl::Status PrepareContext(const ClientOptions& o, grpc::ClientContext* ctx) {
  if (!o.token_file.empty()) {
    auto token = rpc::ReadTokenFile(o.token_file);
    if (!token.ok()) return token.status();
    rpc::AttachToken(*ctx, *token);
  }
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<int64_t>(o.timeout_s * 1000)));
  return absl::OkStatus();
}

}  // namespace e2eaff::cli
