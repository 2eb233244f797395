// QueryBatcher: collects concurrent affordance queries (Affordance.Query) and
// runs them as one contact-predictor forward pass (Trainer::QueryMaps).
//
// Contract:
//  - Submit() is called from any gRPC handler thread and blocks until its
//    query is answered, its deadline passes or the batcher stops.
//  - One executor thread forms batches: it takes the oldest waiting query
//    and waits until max_batch_requests queries (or max_batch_points points)
//    are waiting or max_delay_ms has passed since the oldest arrived, then
//    takes up to those limits (always at least one query, in arrival order)
//    and runs them under the trainer mutex, the same mutex training uses, so
//    a query never sees a half-updated model. With batching off every query
//    runs alone (max batch 1, no delay), still through the same queue.
//  - Each query carries a deadline (the client's, capped by
//    default_deadline_ms when the client sets none). A query whose deadline
//    passes while waiting is removed and answered DEADLINE_EXCEEDED; one
//    whose batch is already running is answered DEADLINE_EXCEEDED and its
//    result dropped.
//  - Cancellation: Submit takes a `cancelled` predicate (the gRPC call's
//    ServerContext::IsCancelled). A query whose client cancels (or whose
//    connection dies) while it waits leaves the queue: its own handler checks
//    every kCancelPoll and answers CANCELLED; the executor drops cancelled
//    queries when it forms a batch (they are never computed); and a full
//    queue is first purged of cancelled queries, so they never count against
//    max_queue. (Without this a burst of abandoned calls kept their places
//    until their deadlines, up to default_deadline_ms, and turned live
//    clients away.)
//  - Overload: when max_queue live queries are already waiting, Submit
//    answers RESOURCE_EXHAUSTED at once (the queue never grows beyond the
//    bound).
//  - model_version != 0 must equal the trainer's model_version() at the time
//    the batch runs (FAILED_PRECONDITION otherwise); every answer carries the
//    version that produced it. All queries of one batch see one version.
//  - Input is validated by the caller (AffordanceService); the trainer's own
//    per-query errors are passed through to that query only.
// Units: metres, any frame (the CP normalises per cloud).
// Threading: thread-safe. The destructor stops the executor and answers
// every waiting query UNAVAILABLE.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "learner/trainer.h"
#include "server/query_options.h"

namespace e2eaff::server {

struct QueryAnswer {
  int64_t model_version = 0;
  std::vector<float> scores;  // one per input point
};

struct QueryBatcherStats {
  int64_t batches = 0;     // batches taken from the queue (answered + failed queries among them)
  int64_t answered = 0;    // queries answered with scores
  int64_t failed = 0;      // taken into a batch but answered with an error (stale model_version, bad points)
  int64_t rejected = 0;    // RESOURCE_EXHAUSTED
  int64_t expired = 0;     // DEADLINE_EXCEEDED
  int64_t cancelled = 0;   // left the queue because the client cancelled (never computed)
  int max_batch_seen = 0;  // largest batch so far
  double run_seconds = 0;  // time spent running batches (under the trainer lock)
};

class QueryBatcher {
 public:
  using Clock = std::chrono::steady_clock;

  QueryBatcher(const QueryBatchOptions& options, learner::Trainer* trainer, std::mutex* trainer_mu);
  ~QueryBatcher();
  QueryBatcher(const QueryBatcher&) = delete;
  QueryBatcher& operator=(const QueryBatcher&) = delete;

  // How often a waiting handler looks at its call's cancellation.
  static constexpr std::chrono::milliseconds kCancelPoll{20};

  // deadline: Clock::time_point::max() for none (default_deadline_ms applies).
  // cancelled: true once the call is abandoned (thread-safe; may be empty).
  absl::StatusOr<QueryAnswer> Submit(geometry::Points points, std::vector<uint8_t> mask, int64_t model_version,
                                     Clock::time_point deadline, std::function<bool()> cancelled = {});

  QueryBatcherStats Stats() const;
  int64_t QueueDepth() const;  // queries waiting now (the /metrics gauge)
  const QueryBatchOptions& options() const { return opts_; }

 private:
  struct Pending {
    geometry::Points points;
    std::vector<uint8_t> mask;
    int64_t model_version = 0;
    Clock::time_point enqueued;
    Clock::time_point deadline;
    std::function<bool()> cancelled;
    bool done = false;
    absl::StatusOr<QueryAnswer> result = absl::UnknownError("not answered");
  };

  void Loop();
  bool IsCancelled(const Pending& p) const { return p.cancelled && p.cancelled(); }
  // Answers and removes every cancelled query of the queue; under mu_.
  // Returns how many.
  int PurgeCancelledLocked();
  void RunBatch(const std::vector<std::shared_ptr<Pending>>& batch);

  const QueryBatchOptions opts_;
  learner::Trainer* trainer_;
  std::mutex* trainer_mu_;

  mutable std::mutex mu_;
  std::condition_variable queue_cv_;  // executor waits for work
  std::condition_variable done_cv_;   // submitters wait for answers
  std::deque<std::shared_ptr<Pending>> queue_;
  int64_t queued_points_ = 0;
  bool stopping_ = false;
  QueryBatcherStats stats_;
  std::thread thread_;
};

}  // namespace e2eaff::server
