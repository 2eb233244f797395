// Fuzz target of the whole Affordance.Query handler: validation, the
// batcher, the contact predictor's forward pass and the answer
// (server/affordance_service.cc, server/query_batcher.cc,
// learner/trainer_query.cc).
//
// Input: a serialized v1::QueryRequest (unparsable bytes are dropped, as gRPC
// drops them; the corpus format of query_request). One server side is built
// once per process: an untrained Trainer of a small configuration (the same
// CP code as the presets', fewer channels), a QueryBatcher and the
// AffordanceService for push_drawer with max_points 16384. Checks:
//  - a rejection is INVALID_ARGUMENT / FAILED_PRECONDITION with a message of
//    at most 1 KB (echoed input is cut, rpc/echo.h);
//  - an answer has the request's task, the trainer's model version and one
//    score per input point, each finite and in [0, 1], 0 off the mask;
//  - batching isolates queries: the fuzzed points scored in one
//    Trainer::QueryMaps call beside a fixed reference cloud give the
//    handler's scores, and the reference its scores alone (within 1e-4).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <memory>
#include <mutex>

#include <grpcpp/server_context.h>

#include "absl/strings/str_cat.h"
#include "e2eaff/v1/affordance.pb.h"
#include "server/affordance_service.h"
#include "server/query_batcher.h"
#include "server/query_validation.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/learner/toy_env.h"

namespace e2eaff::fuzz {
namespace {

constexpr int kMaxPoints = 16384;
constexpr float kBatchTolerance = 1e-4f;

struct QueryServer {
  std::unique_ptr<learner::Trainer> trainer;
  std::mutex mu;
  std::unique_ptr<server::QueryBatcher> batcher;
  std::unique_ptr<server::AffordanceService> service;
  geometry::LabeledCloud reference;
  std::vector<float> reference_alone;

  QueryServer() {
    learner::LearnerConfig c = learner::testing::TinyConfig();
    auto t = learner::Trainer::Create(c, learner::testing::ToyObjects(2, 300),
                                      learner::testing::ToyFingers(c.observation.finger_points), {"a", "b"});
    FuzzCheck(t.ok(), absl::StrCat("trainer set-up: ", t.status().ToString()));
    trainer = std::move(*t);
    server::QueryBatchOptions opts;
    opts.max_delay_ms = 0;  // one query at a time: no reason to wait for company
    batcher = std::make_unique<server::QueryBatcher>(opts, trainer.get(), &mu);
    service = std::make_unique<server::AffordanceService>(trainer.get(), &mu, batcher.get(), v1::TASK_PUSH_DRAWER,
                                                          kMaxPoints,
                                                          std::vector<const assets::CatalogueObject*>{});
    reference = learner::testing::ToyCloud(200, 0.3f);
    auto alone = trainer->QueryMap(reference.points, reference.on_target);
    FuzzCheck(alone.ok(), "reference query failed");
    reference_alone = *alone;
  }
};

// With E2EAFF_FUZZ_STATS=1 set, how many parsed requests were answered (so
// reached the CP) is printed at exit: a corpus that never gets past
// validation would fuzz only what query_request already covers.
struct Counts {
  long parsed = 0, answered = 0;
  ~Counts() {
    const char* on = std::getenv("E2EAFF_FUZZ_STATS");
    if (on != nullptr && std::string(on) == "1")
      std::fprintf(stderr, "query_handler: %ld of %ld parsed requests answered\n", answered, parsed);
  }
};
Counts counts;

QueryServer& Server() {
  static QueryServer* server = new QueryServer();  // lives to process exit (the batcher's thread)
  return *server;
}

void CheckRejection(const grpc::Status& st) {
  FuzzCheck(st.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
                st.error_code() == grpc::StatusCode::FAILED_PRECONDITION,
            absl::StrCat("unexpected status ", st.error_code(), ": ", st.error_message()));
  FuzzCheck(!st.error_message().empty(), "a rejection without a message");
  FuzzCheck(st.error_message().size() <= 1024, absl::StrCat("a ", st.error_message().size(), "-byte message"));
}

void CheckBatchIsolation(QueryServer& s, const server::ValidQuery& q, const v1::QueryResponse& resp) {
  std::vector<learner::MapQuery> qs(2);
  qs[0].points = &q.points;
  qs[0].mask = &q.mask;
  qs[1].points = &s.reference.points;
  qs[1].mask = &s.reference.on_target;
  std::vector<absl::StatusOr<std::vector<float>>> batched;
  {
    std::lock_guard<std::mutex> lock(s.mu);
    batched = s.trainer->QueryMaps(qs);
  }
  FuzzCheck(batched.size() == 2 && batched[0].ok() && batched[1].ok(), "a batched query failed");
  for (int i = 0; i < resp.scores_size(); ++i)
    FuzzCheck(std::fabs((*batched[0])[i] - resp.scores(i)) <= kBatchTolerance,
              absl::StrCat("point ", i, ": batched ", (*batched[0])[i], " alone ", resp.scores(i)));
  for (size_t i = 0; i < s.reference_alone.size(); ++i)
    FuzzCheck(std::fabs((*batched[1])[i] - s.reference_alone[i]) <= kBatchTolerance,
              absl::StrCat("reference point ", i, " changed beside the fuzzed query"));
}

}  // namespace

int QueryHandlerTarget(const uint8_t* data, size_t size) {
  v1::QueryRequest req;
  if (!req.ParseFromArray(data, static_cast<int>(size))) return 0;
  ++counts.parsed;
  QueryServer& s = Server();
  grpc::ServerContext ctx;  // no deadline, never cancelled
  v1::QueryResponse resp;
  const grpc::Status st = s.service->Query(&ctx, &req, &resp);
  if (!st.ok()) {
    CheckRejection(st);
    return 0;
  }
  auto q = server::ValidateQueryRequest(req, v1::TASK_PUSH_DRAWER, kMaxPoints);
  FuzzCheck(q.ok(), "the handler answered a request that validation rejects");
  const int n = static_cast<int>(q->points.size());
  FuzzCheck(resp.task() == v1::TASK_PUSH_DRAWER, "answer of another task");
  FuzzCheck(resp.model_version() == s.trainer->model_version(), "answer of another model version");
  FuzzCheck(resp.scores_size() == n, absl::StrCat(resp.scores_size(), " scores for ", n, " points"));
  for (int i = 0; i < n; ++i) {
    const float v = resp.scores(i);
    FuzzCheck(std::isfinite(v) && v >= 0.f && v <= 1.f, absl::StrCat("score ", i, " is ", v));
    if (!q->mask.empty() && q->mask[i] == 0) FuzzCheck(v == 0.f, absl::StrCat("score ", i, " off the mask is ", v));
  }
  CheckBatchIsolation(s, *q, resp);
  ++counts.answered;
  return 0;
}

const std::vector<FuzzTarget>& TorchFuzzTargets() {
  static const std::vector<FuzzTarget> kTargets = {{"query_handler", &QueryHandlerTarget}};
  return kTargets;
}

}  // namespace e2eaff::fuzz
