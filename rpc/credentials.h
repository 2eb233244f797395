// Transport security and the bearer token, shared by the server, the workers
// and the CLI.
//
// Contract: with a certificate and key the server listens with TLS; without
// them it listens in plain text (tests, loopback). Clients use TLS when given
// a CA file (the server's certificate must verify against it and match the
// host name, or `tls_target_name` when set). Tokens travel as
// "authorization: Bearer <token>" metadata. Errors name the file that could
// not be read.
#pragma once

#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace e2eaff::rpc {

// Reads a whole file (certificates, keys, token files).
absl::StatusOr<std::string> ReadTextFile(const std::string& path);

// Reads a token file: the first line, trimmed. Fails on an empty token.
absl::StatusOr<std::string> ReadTokenFile(const std::string& path);

struct ServerTls {
  std::string cert_file;  // PEM certificate chain; empty = plain text
  std::string key_file;   // PEM private key
};
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTls& tls);

struct ClientTls {
  std::string ca_file;          // PEM root(s); empty = plain text
  std::string tls_target_name;  // overrides the name checked in the cert
};
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(
    const std::string& address, const ClientTls& tls);

// Adds the bearer token (if any) to a call.
void AttachToken(grpc::ClientContext& ctx, const std::string& token);

// OK when `token` is empty (auth disabled) or the call carries it; else
// UNAUTHENTICATED. Comparison is constant-time.
grpc::Status CheckToken(const grpc::ServerContext& ctx, const std::string& token);

// absl::Status -> grpc::Status with the same code and message.
grpc::Status ToGrpc(const absl::Status& status);
absl::Status FromGrpc(const grpc::Status& status);

}  // namespace e2eaff::rpc
