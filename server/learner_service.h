// gRPC front of the Learner service: token check, then Join / FetchAsset /
// Rollout are handed to the RolloutHub and the AssetStore.
#pragma once

#include <string>

#include "e2eaff/v1/learner.grpc.pb.h"
#include "server/asset_store.h"
#include "server/rollout_hub.h"

namespace e2eaff::server {

class LearnerService final : public v1::Learner::Service {
 public:
  LearnerService(RolloutHub* hub, const AssetStore* assets, std::string token)
      : hub_(hub), assets_(assets), token_(std::move(token)) {}

  grpc::Status Join(grpc::ServerContext* ctx, const v1::JoinRequest* req,
                    v1::JoinResponse* resp) override;
  grpc::Status FetchAsset(grpc::ServerContext* ctx, const v1::FetchAssetRequest* req,
                          grpc::ServerWriter<v1::AssetChunk>* writer) override;
  grpc::Status Rollout(
      grpc::ServerContext* ctx,
      grpc::ServerReaderWriter<v1::ServerMessage, v1::WorkerMessage>* stream) override;

 private:
  RolloutHub* hub_;
  const AssetStore* assets_;
  std::string token_;
};

}  // namespace e2eaff::server
