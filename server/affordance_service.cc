#include "server/affordance_service.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "rpc/credentials.h"
#include "rpc/echo.h"
#include "server/run_config.h"

namespace e2eaff::server {

namespace {
// Far beyond any object (the CP normalises position and scale anyway); keeps
// float arithmetic on the cloud well away from overflow and precision loss.
constexpr float kMaxCoordinateM = 1e4f;

grpc::Status Invalid(const std::string& what) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, what);
}
}  // namespace

grpc::Status AffordanceService::Query(grpc::ServerContext* ctx, const v1::QueryRequest* req,
                                      v1::QueryResponse* resp) {
  if (!v1::Task_IsValid(req->task())) {
    // proto3 enums are open: any int32 arrives. Name the number, not the
    // "unspecified" a switch over the known values would give.
    return Invalid(absl::StrCat("task = ", static_cast<int>(req->task()),
                                " is not a value of e2eaff.v1.Task (0 = any, i.e. the server's; 1 close_door, "
                                "2 open_door, 3 push_drawer, 4 pull_drawer)"));
  }
  if (req->task() != v1::TASK_UNSPECIFIED && req->task() != task_) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                        absl::StrCat("task ", TaskName(req->task()), " is not served here; this server serves ",
                                     TaskName(task_)));
  }
  const v1::FloatArray& pts = req->points();
  if (pts.shape_size() != 2 || pts.shape(1) != 3) {
    return Invalid(absl::StrCat("points.shape must be [n, 3], got [", absl::StrJoin(pts.shape(), ", "), "]"));
  }
  const int64_t n = pts.shape(0);
  if (n < 16 || n > max_points_) {
    return Invalid(absl::StrCat("points: n = ", n, " outside [16, ", max_points_, "]"));
  }
  if (pts.values_size() != n * 3) {
    return Invalid(absl::StrCat("points has ", pts.values_size(), " values for shape [", n, ", 3]"));
  }
  geometry::Points points(n);
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      const float v = pts.values(i * 3 + k);
      if (!std::isfinite(v)) {
        return Invalid(absl::StrCat("points.values[", i * 3 + k, "] = ", v, " is not a finite coordinate"));
      }
      if (std::fabs(v) > kMaxCoordinateM) {
        return Invalid(absl::StrCat("points.values[", i * 3 + k, "] = ", v, " m is out of range: coordinates must be in [-",
                                    kMaxCoordinateM, ", ", kMaxCoordinateM, "] m"));
      }
      points[i][k] = v;
    }
  }
  std::vector<uint8_t> mask;
  if (req->target_mask_size() != 0) {
    if (req->target_mask_size() != n) {
      return Invalid(absl::StrCat("target_mask has ", req->target_mask_size(), " values for ", n, " points"));
    }
    mask.resize(n);
    bool any = false;
    for (int64_t i = 0; i < n; ++i) {
      const float m = req->target_mask(i);
      if (m != 0.f && m != 1.f) return Invalid(absl::StrCat("target_mask[", i, "] = ", m, " is not 0 or 1"));
      mask[i] = m != 0.f;
      any |= mask[i];
    }
    if (!any) return Invalid("target_mask marks no point as the target part");
  }
  QueryBatcher::Clock::time_point deadline = QueryBatcher::Clock::time_point::max();
  const auto sys_now = std::chrono::system_clock::now();
  const auto client_deadline = ctx->deadline();
  if (client_deadline < sys_now + std::chrono::hours(24 * 365)) {
    deadline = QueryBatcher::Clock::now() +
               std::chrono::duration_cast<QueryBatcher::Clock::duration>(client_deadline - sys_now);
  }
  auto answer = batcher_->Submit(std::move(points), std::move(mask), req->model_version(), deadline,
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
