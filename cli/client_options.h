// Connection options shared by the e2eaffctl subcommands that talk to a
// running e2eaff-server over gRPC (query-affordance, dataset render): the
// address, the bearer token file, TLS (a CA file enables it, as for `status`)
// and the call deadline.
// Contract: MakeContext attaches the token (when a file is given) and the
// deadline; errors (unreadable token / CA) come back as a Status naming the file.
// Thread-compatible.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"

namespace e2eaff::cli {

struct ClientOptions {
  std::string address = "127.0.0.1:50051";  // the default config's server.listen
  std::string token_file;
  std::string tls_ca;
  std::string tls_target_name;
  double timeout_s = 30;
};

void AddClientOptions(CLI::App* cmd, ClientOptions* o);
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeClientChannel(const ClientOptions& o);
absl::Status PrepareContext(const ClientOptions& o, grpc::ClientContext* ctx);

}  // namespace e2eaff::cli
