// gRPC front of the Admin service. The server's main wires its callbacks; the
// service checks the token and turns absl errors into gRPC codes.
#pragma once

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "e2eaff/v1/admin.grpc.pb.h"

namespace e2eaff::server {

struct AdminHooks {
  std::function<v1::StatusResponse()> status;
  std::function<absl::StatusOr<v1::CheckpointResponse>()> checkpoint;
  std::function<absl::StatusOr<v1::EvaluateResponse>(const v1::EvaluateRequest&)> evaluate;
  std::function<void(bool checkpoint)> shutdown;
};

class AdminService final : public v1::Admin::Service {
 public:
  AdminService(AdminHooks hooks, std::string token)
      : hooks_(std::move(hooks)), token_(std::move(token)) {}

  grpc::Status Status(grpc::ServerContext* ctx, const v1::StatusRequest* req,
                      v1::StatusResponse* resp) override;
  grpc::Status Checkpoint(grpc::ServerContext* ctx, const v1::CheckpointRequest* req,
                          v1::CheckpointResponse* resp) override;
  grpc::Status Evaluate(grpc::ServerContext* ctx, const v1::EvaluateRequest* req,
                        v1::EvaluateResponse* resp) override;
  grpc::Status Shutdown(grpc::ServerContext* ctx, const v1::ShutdownRequest* req,
                        v1::ShutdownResponse* resp) override;

 private:
  AdminHooks hooks_;
  std::string token_;
};

}  // namespace e2eaff::server
