#include "server/query_batcher.h"

#include <algorithm>
#include <set>
#include <string>
#include <type_traits>

#include "absl/strings/str_cat.h"

namespace e2eaff::server {

QueryBatcher::QueryBatcher(const QueryBatchOptions& options, learner::Trainer* trainer, std::mutex* trainer_mu)
    : opts_(options), trainer_(trainer), trainer_mu_(trainer_mu) {
  thread_ = std::thread([this] { Loop(); });
}

QueryBatcher::~QueryBatcher() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
    for (auto& p : queue_) {
      p->done = true;
      p->result = absl::UnavailableError("the server is stopping");
    }
    queue_.clear();
    queued_points_ = 0;
  }
  queue_cv_.notify_all();
  done_cv_.notify_all();
  thread_.join();
}

absl::StatusOr<QueryAnswer> QueryBatcher::Submit(geometry::Points points, std::vector<uint8_t> mask,
                                                 int64_t model_version, Clock::time_point deadline,
                                                 std::function<bool()> cancelled) {
  const Clock::time_point now = Clock::now();
  const auto cap = now + std::chrono::microseconds(static_cast<int64_t>(opts_.default_deadline_ms * 1000));
  deadline = std::min(deadline, cap);
  auto p = std::make_shared<Pending>();
  p->points = std::move(points);
  p->mask = std::move(mask);
  p->model_version = model_version;
  p->enqueued = now;
  p->deadline = deadline;
  p->cancelled = std::move(cancelled);
  std::unique_lock<std::mutex> lock(mu_);
  if (stopping_) return absl::UnavailableError("the server is stopping");
  if (deadline <= now) {
    ++stats_.expired;
    return absl::DeadlineExceededError("query deadline passed before it was queued");
  }
  if (IsCancelled(*p)) {
    ++stats_.cancelled;
    return absl::CancelledError("the call was cancelled before its query was queued");
  }
  // Abandoned calls must not hold places a live client could use.
  if (static_cast<int>(queue_.size()) >= opts_.max_queue) PurgeCancelledLocked();
  if (static_cast<int>(queue_.size()) >= opts_.max_queue) {
    ++stats_.rejected;
    return absl::ResourceExhaustedError(absl::StrCat("query queue is full (", queue_.size(),
                                                     " waiting, server.query.max_queue = ", opts_.max_queue,
                                                     "); retry later"));
  }
  queued_points_ += static_cast<int64_t>(p->points.size());
  queue_.push_back(p);
  queue_cv_.notify_one();
  // Removes p from the queue if it is still there (true) so the executor
  // never runs it; false when its batch already took it.
  auto leave_queue = [&] {
    auto it = std::find(queue_.begin(), queue_.end(), p);
    if (it == queue_.end()) return false;
    queued_points_ -= static_cast<int64_t>(p->points.size());
    queue_.erase(it);
    queue_cv_.notify_one();  // the executor may be waiting on it for company
    return true;
  };
  while (true) {
    // Wake every kCancelPoll to notice a cancelled call: gRPC's synchronous
    // API has no cancellation callback.
    const Clock::time_point wake = p->cancelled ? std::min(deadline, Clock::now() + kCancelPoll) : deadline;
    if (done_cv_.wait_until(lock, wake, [&] { return p->done; })) return std::move(p->result);
    // gRPC also marks a call cancelled when its deadline passes (the same
    // deadline as ours): that is an expiry, counted and answered as such.
    if (IsCancelled(*p) && Clock::now() + std::chrono::milliseconds(1) < deadline) {
      // Still queued: it leaves and is never computed. Already running: its
      // result is dropped (nobody is listening).
      const bool was_queued = leave_queue();
      if (was_queued) ++stats_.cancelled;
      return absl::CancelledError(was_queued ? "the call was cancelled while its query waited"
                                             : "the call was cancelled while its query ran");
    }
    if (Clock::now() >= deadline) break;
  }
  leave_queue();
  ++stats_.expired;
  return absl::DeadlineExceededError(
      absl::StrCat("query deadline passed after ",
                   std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - now).count(),
                   " ms (waiting or running)"));
}

int QueryBatcher::PurgeCancelledLocked() {
  int n = 0;
  for (auto it = queue_.begin(); it != queue_.end();) {
    Pending& q = **it;
    if (!IsCancelled(q)) {
      ++it;
      continue;
    }
    queued_points_ -= static_cast<int64_t>(q.points.size());
    q.done = true;
    // gRPC cancels a call whose deadline passed, too: count that as expired.
    if (Clock::now() + std::chrono::milliseconds(1) >= q.deadline) {
      q.result = absl::DeadlineExceededError("query deadline passed while it waited");
      ++stats_.expired;
    } else {
      q.result = absl::CancelledError("the call was cancelled while its query waited");
      ++stats_.cancelled;
    }
    it = queue_.erase(it);
    ++n;
  }
  if (n > 0) done_cv_.notify_all();
  return n;
}

int64_t QueryBatcher::QueueDepth() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int64_t>(queue_.size());
}

QueryBatcherStats QueryBatcher::Stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void QueryBatcher::Loop() {
  const int max_requests = opts_.batching ? opts_.max_batch_requests : 1;
  const auto max_delay = opts_.batching ? std::chrono::microseconds(static_cast<int64_t>(opts_.max_delay_ms * 1000))
                                        : std::chrono::microseconds(0);
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    queue_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
    if (stopping_) return;
    // Wait for company until the batch is full or the oldest has waited enough.
    // (Re-evaluated on every wake-up: the oldest may have expired meanwhile.)
    // Cancelled queries are no company (and must not be the oldest).
    while (!stopping_ && (PurgeCancelledLocked(), !queue_.empty()) &&
           static_cast<int>(queue_.size()) < max_requests &&
           !(opts_.batching && queued_points_ >= opts_.max_batch_points)) {
      const Clock::time_point until = queue_.front()->enqueued + max_delay;
      if (Clock::now() >= until) break;
      queue_cv_.wait_until(lock, until);
    }
    if (stopping_) return;
    // Last look before computing: a call cancelled during the delay is not
    // run. (Checked only while the query is queued, under mu_: once taken
    // into a batch its handler may return, and its ServerContext with it.)
    PurgeCancelledLocked();
    if (queue_.empty()) continue;  // every waiting query expired or was cancelled
    std::vector<std::shared_ptr<Pending>> batch;
    int64_t points = 0;
    while (!queue_.empty() && static_cast<int>(batch.size()) < max_requests) {
      const int64_t n = static_cast<int64_t>(queue_.front()->points.size());
      if (!batch.empty() && points + n > opts_.max_batch_points) break;
      points += n;
      batch.push_back(queue_.front());
      queue_.pop_front();
      queued_points_ -= n;
    }
    lock.unlock();
    const Clock::time_point t0 = Clock::now();
    RunBatch(batch);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    lock.lock();
    stats_.run_seconds += secs;
    ++stats_.batches;
    stats_.max_batch_seen = std::max(stats_.max_batch_seen, static_cast<int>(batch.size()));
    for (auto& p : batch) {
      ++(p->result.ok() ? stats_.answered : stats_.failed);
      p->done = true;
    }
    done_cv_.notify_all();
  }
}

void QueryBatcher::RunBatch(const std::vector<std::shared_ptr<Pending>>& batch) {
  std::lock_guard<std::mutex> tlock(*trainer_mu_);
  const int64_t version = trainer_->model_version();
  std::vector<learner::MapQuery> queries;
  std::vector<size_t> index;  // batch position of each query run
  for (size_t i = 0; i < batch.size(); ++i) {
    Pending& p = *batch[i];
    if (p.model_version != 0 && p.model_version != version) {
      p.result = absl::FailedPreconditionError(absl::StrCat("model_version ", p.model_version,
                                                            " is not held; the current version is ", version));
      continue;
    }
    learner::MapQuery q;
    q.points = &p.points;
    q.mask = &p.mask;
    queries.push_back(q);
    index.push_back(i);
  }
  if (queries.empty()) return;
  auto results = trainer_->QueryMaps(queries);
  for (size_t k = 0; k < index.size(); ++k) {
    Pending& p = *batch[index[k]];
    if (!results[k].ok()) {
      p.result = results[k].status();
    } else {
      QueryAnswer a;
      a.model_version = version;
      a.scores = std::move(*results[k]);
      p.result = std::move(a);
    }
  }
}

}  // namespace e2eaff::server
