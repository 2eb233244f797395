// gRPC front of the Affordance service: per-point contact scores from the
// contact predictor for any point cloud, and the current map of a catalogue
// object. Queries need no token (they can be opened to clients without the
// training token).
//
// Contract: every request field is validated (shape [n, 3] with
// 16 <= n <= max_points, finite coordinates with |x| <= 1e4 m, a mask of n
// zeros/ones or none, a known task value that is 0 or the server's task,
// model_version 0 or the current one) before the model is touched; errors
// are INVALID_ARGUMENT / FAILED_PRECONDITION / NOT_FOUND naming the field
// and the bad value (echoed strings cut to 64 bytes, rpc/echo.h). A
// cancelled call leaves the batcher's queue (server/query_batcher.h). Valid queries go through the QueryBatcher (batched forward
// passes, deadlines, RESOURCE_EXHAUSTED when its queue is full); the call's
// gRPC deadline is the query's deadline. Thread-safe: the Trainer is used
// under `mu` (ObjectMap) or by the batcher under the same mutex.
#pragma once

#include <functional>
#include <mutex>
#include <vector>

#include "assets/catalogue.h"
#include "e2eaff/v1/affordance.grpc.pb.h"
#include "learner/trainer.h"
#include "server/query_batcher.h"

namespace e2eaff::server {

class AffordanceService final : public v1::Affordance::Service {
 public:
  AffordanceService(learner::Trainer* trainer, std::mutex* mu, QueryBatcher* batcher, v1::Task task,
                    int max_points, std::vector<const assets::CatalogueObject*> objects)
      : trainer_(trainer), mu_(mu), batcher_(batcher), task_(task), max_points_(max_points),
        objects_(std::move(objects)) {}

  grpc::Status Query(grpc::ServerContext* ctx, const v1::QueryRequest* req,
                     v1::QueryResponse* resp) override;
  // Called after every Query with its latency (seconds, validation to
  // answer) and outcome; set before serving. Must be thread-safe.
  void set_query_observer(std::function<void(double seconds, grpc::StatusCode code)> observer) {
    on_query_ = std::move(observer);
  }
  grpc::Status ObjectMap(grpc::ServerContext* ctx, const v1::ObjectMapRequest* req,
                         v1::ObjectMapResponse* resp) override;

 private:
  learner::Trainer* trainer_;
  std::mutex* mu_;
  QueryBatcher* batcher_;
  v1::Task task_;
  int max_points_;
  std::vector<const assets::CatalogueObject*> objects_;
  std::function<void(double, grpc::StatusCode)> on_query_;

  grpc::Status QueryUnobserved(grpc::ServerContext* ctx, const v1::QueryRequest* req, v1::QueryResponse* resp);
};

}  // namespace e2eaff::server
