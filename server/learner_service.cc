#include "server/learner_service.h"

#include "rpc/credentials.h"

namespace e2eaff::server {

grpc::Status LearnerService::Join(grpc::ServerContext* ctx, const v1::JoinRequest* req,
                                  v1::JoinResponse* resp) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  auto joined = hub_->Join(*req, ctx->peer());
  if (!joined.ok()) return rpc::ToGrpc(joined.status());
  *resp = std::move(*joined);
  return grpc::Status::OK;
}

grpc::Status LearnerService::FetchAsset(grpc::ServerContext* ctx, const v1::FetchAssetRequest* req,
                                        grpc::ServerWriter<v1::AssetChunk>* writer) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  if (req->asset_hash().empty() || req->asset_hash().size() > 128) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "asset_hash must be 1..128 bytes");
  }
  return rpc::ToGrpc(assets_->Stream(req->asset_hash(), [&](const v1::AssetChunk& chunk) {
    return !ctx->IsCancelled() && writer->Write(chunk);
  }));
}

grpc::Status LearnerService::Rollout(
    grpc::ServerContext* ctx,
    grpc::ServerReaderWriter<v1::ServerMessage, v1::WorkerMessage>* stream) {
  if (auto st = rpc::CheckToken(*ctx, token_); !st.ok()) return st;
  return hub_->ServeStream(ctx, stream);
}

}  // namespace e2eaff::server
