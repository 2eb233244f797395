#include "server/admin_service.h"

#include "rpc/credentials.h"

namespace e2eaff::server {

namespace {
grpc::Status Unimplemented(const char* what) {
  return grpc::Status(grpc::StatusCode::UNIMPLEMENTED,
                      std::string(what) + " is not available in this server mode");
}
}  // namespace

grpc::Status AdminService::Status(grpc::ServerContext* ctx, const v1::StatusRequest*,
                                  v1::StatusResponse* resp) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  if (!hooks_.status) return Unimplemented("Status");
  *resp = hooks_.status();
  return grpc::Status::OK;
}

grpc::Status AdminService::Checkpoint(grpc::ServerContext* ctx, const v1::CheckpointRequest*,
                                      v1::CheckpointResponse* resp) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  if (!hooks_.checkpoint) return Unimplemented("Checkpoint");
  auto r = hooks_.checkpoint();
  if (!r.ok()) return rpc::ToGrpc(r.status());
  *resp = *r;
  return grpc::Status::OK;
}

grpc::Status AdminService::Evaluate(grpc::ServerContext* ctx, const v1::EvaluateRequest* req,
                                    v1::EvaluateResponse* resp) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  if (!hooks_.evaluate) {
    return grpc::Status(grpc::StatusCode::UNIMPLEMENTED,
                        "this server does not evaluate (training / serving mode); run an evaluation server: "
                        "e2eaff-server --evaluate CHECKPOINT --split S, or e2eaffctl eval --checkpoint C");
  }
  if (req->split() != "train" && req->split() != "test") {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "split must be 'train' or 'test'");
  }
  if (req->rounds() < 0 || req->rounds() > 1000 || req->replicas() < 0 || req->replicas() > 1024) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        "rounds must be in [0, 1000] and replicas in [0, 1024] (0 = default)");
  }
  auto r = hooks_.evaluate(*req);
  if (!r.ok()) return rpc::ToGrpc(r.status());
  *resp = *r;
  return grpc::Status::OK;
}

grpc::Status AdminService::Shutdown(grpc::ServerContext* ctx, const v1::ShutdownRequest* req,
                                    v1::ShutdownResponse*) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  if (!hooks_.shutdown) return Unimplemented("Shutdown");
  hooks_.shutdown(req->checkpoint());
  return grpc::Status::OK;
}

}  // namespace e2eaff::server
