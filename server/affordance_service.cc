#include "server/affordance_service.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "rpc/credentials.h"
#include "rpc/echo.h"
#include "server/query_validation.h"
#include "server/run_config.h"

namespace e2eaff::server {

grpc::Status AffordanceService::Query(grpc::ServerContext* ctx, const v1::QueryRequest* req,
                                      v1::QueryResponse* resp) {
  const auto start = std::chrono::steady_clock::now();
  grpc::Status st = QueryUnobserved(ctx, req, resp);
  if (on_query_) on_query_(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
                           st.error_code());
  return st;
}

grpc::Status AffordanceService::QueryUnobserved(grpc::ServerContext* ctx, const v1::QueryRequest* req,
                                                v1::QueryResponse* resp) {
  auto valid = ValidateQueryRequest(*req, task_, max_points_);
  if (!valid.ok()) return rpc::ToGrpc(valid.status());
  QueryBatcher::Clock::time_point deadline = QueryBatcher::Clock::time_point::max();
  const auto sys_now = std::chrono::system_clock::now();
  const auto client_deadline = ctx->deadline();
  if (client_deadline < sys_now + std::chrono::hours(24 * 365)) {
    deadline = QueryBatcher::Clock::now() +
               std::chrono::duration_cast<QueryBatcher::Clock::duration>(client_deadline - sys_now);
  }
  auto answer = batcher_->Submit(std::move(valid->points), std::move(valid->mask), req->model_version(), deadline,
                                 [ctx] { return ctx->IsCancelled(); });
  if (!answer.ok()) return rpc::ToGrpc(answer.status());
  resp->set_task(task_);
  resp->set_model_version(answer->model_version);
  resp->mutable_scores()->Assign(answer->scores.begin(), answer->scores.end());
  return grpc::Status::OK;
}

grpc::Status AffordanceService::ObjectMap(grpc::ServerContext*, const v1::ObjectMapRequest* req,
                                          v1::ObjectMapResponse* resp) {
  int index = -1;
  for (size_t i = 0; i < objects_.size(); ++i) {
    if (objects_[i]->object.id == req->object_id()) index = static_cast<int>(i);
  }
  if (index < 0) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND,
                        absl::StrCat("object_id '", rpc::EchoForError(req->object_id()),
                                     "' is not an object of this run"));
  }
  std::lock_guard<std::mutex> lock(*mu_);
  auto map = trainer_->ObjectMap(index);
  if (!map.ok()) return rpc::ToGrpc(map.status());
  auto prepared = trainer_->ObjectPoints(index);
  if (!prepared.ok()) return rpc::ToGrpc(prepared.status());
  resp->set_object_id(req->object_id());
  resp->set_task(task_);
  resp->set_model_version(trainer_->model_version());
  auto* p = resp->mutable_points();
  p->add_shape(static_cast<int64_t>(prepared->closed_in_object.size()));
  p->add_shape(3);
  for (const auto& v : prepared->closed_in_object) {
    p->add_values(v.x());
    p->add_values(v.y());
    p->add_values(v.z());
  }
  for (float m : prepared->mask_f) resp->add_target_mask(m);
  for (float s : *map) resp->add_scores(s);
  return grpc::Status::OK;
}

}  // namespace e2eaff::server
