// The iteration schedule of the rollout hub: when the PPO update runs
// relative to collection, and the per-iteration metrics row.
//
// sync (the paper's schedule, server.schedule = "sync"): when every recording
//   slot is held, Update() runs on the training thread; the workers idle
//   until the new policy's actions go out.
// overlapped (default): when every recording slot is held, StartUpdate()
//   releases the held slots at once with the current policy k and the update
//   runs on the trainer's update thread, while the workers collect the next
//   rollout under policy k. When the update is done (the backend's callback
//   sets update_done_signal_), FinishUpdate() commits policy k + 1, which
//   acts from the next batch of reports on. A rollout that completes while
//   its predecessor's update still runs is held until that update commits, so
//   no sample is more than one version old (Sample Factory / APPO's bounded
//   lag, with PPO's clip on the importance ratio and no V-trace).
// An iteration's row is written when its update commits; its wall time runs
// from the previous commit.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "platform/heap_usage.h"
#include "server/rollout_hub.h"

namespace e2eaff::server {
namespace {

using Clock = std::chrono::steady_clock;

double ProcessCpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(ru.ru_utime) + s(ru.ru_stime);
}

}  // namespace

const char* ScheduleName(Schedule s) { return s == Schedule::kSync ? "sync" : "overlapped"; }

absl::StatusOr<Schedule> ParseSchedule(const std::string& name) {
  if (name == "sync") return Schedule::kSync;
  if (name == "overlapped") return Schedule::kOverlapped;
  return absl::InvalidArgumentError(absl::StrCat("server.schedule: must be \"sync\" or \"overlapped\", got \"", name, "\""));
}

// Shares are of this iteration's wall time. The core-seconds split charges
// each part its CPU time per 1,000 env steps: physics = the workers' process
// CPU (as they report it), inference = observation assembly + policy forward
// on the training thread, ppo / cp = the update's thread, server_other = the
// rest of this process (gRPC, validation, the hub), idle = what the machine's
// cores (online CPUs) left unused, meaningful when the workers are local.
void RolloutHub::AddTimingLocked(double iteration_s, nlohmann::json* row) const {
  const IterationTiming& t = timing_;
  std::vector<double> lat = t.inference_latency_s;
  std::sort(lat.begin(), lat.end());
  auto quantile_ms = [&](double q) {
    if (lat.empty()) return 0.0;
    return 1e3 * lat[std::min(lat.size() - 1, static_cast<size_t>(q * static_cast<double>(lat.size())))];
  };
  const int workers = std::max(1, AttachedWorkersLocked());
  auto share = [&](double s) { return iteration_s > 0 ? s / iteration_s : 0.0; };
  (*row)["episodes"] = t.episodes;
  if (t.episodes > 0) {
    (*row)["episode_success_final"] = static_cast<double>(t.episodes_final_success) / t.episodes;
    (*row)["episode_success_any"] = static_cast<double>(t.episodes_any_success) / t.episodes;
  }
  (*row)["inference_calls"] = t.inference_calls;
  (*row)["inference_batch_mean"] =
      t.inference_calls > 0 ? static_cast<double>(t.inference_reports) / t.inference_calls : 0.0;
  (*row)["inference_seconds"] = t.inference_seconds;
  (*row)["inference_latency_p50_ms"] = quantile_ms(0.5);
  (*row)["inference_latency_p99_ms"] = quantile_ms(0.99);
  (*row)["inference_share"] = share(t.inference_seconds);
  (*row)["worker_physics_seconds"] = t.worker_physics_seconds;
  (*row)["worker_cpu_seconds"] = t.worker_cpu_seconds;
  (*row)["physics_share"] = share(t.worker_physics_seconds / workers);
  const double ppo = row->value("ppo_seconds", 0.0);
  const double cp = row->value("cp_seconds", 0.0) + row->value("map_seconds", 0.0);
  (*row)["ppo_share"] = share(ppo);
  (*row)["cp_share"] = share(cp);

  const double steps = static_cast<double>(env_steps_ - steps_at_iteration_start_);
  if (steps <= 0) return;
  const double per_k = 1000.0 / steps;
  const double physics = t.worker_cpu_seconds > 0 ? t.worker_cpu_seconds : t.worker_physics_seconds;
  const double inference = row->value("act_cpu_seconds", 0.0);
  const double ppo_cpu = row->value("ppo_cpu_seconds", 0.0);
  const double cp_cpu = row->value("cp_cpu_seconds", 0.0);
  const double server_cpu = ProcessCpuSeconds() - process_cpu_at_iteration_start_;
  const double cores = static_cast<double>(std::max(1L, sysconf(_SC_NPROCESSORS_ONLN)));
  nlohmann::json cs;
  cs["physics"] = physics * per_k;
  cs["inference"] = inference * per_k;
  cs["ppo"] = ppo_cpu * per_k;
  cs["cp"] = cp_cpu * per_k;
  cs["server_other"] = std::max(0.0, server_cpu - inference - ppo_cpu - cp_cpu) * per_k;
  cs["idle"] = std::max(0.0, cores * iteration_s - physics - server_cpu) * per_k;
  (*row)["core_seconds_per_1k_steps"] = cs;
  (*row)["cores"] = cores;
  (*row)["busy_share"] = iteration_s > 0 ? std::min(1.0, (physics + server_cpu) / (cores * iteration_s)) : 0.0;
}

absl::StatusOr<nlohmann::json> RolloutHub::IterationRowLocked(nlohmann::json metrics) {
  ++iteration_;
  const double secs = std::chrono::duration<double>(Clock::now() - iteration_started_).count();
  nlohmann::json row = std::move(metrics);
  row["iteration"] = iteration_;
  row["env_steps"] = env_steps_;
  row["iteration_seconds"] = secs;
  row["env_steps_per_s"] = secs > 0 ? (env_steps_ - steps_at_iteration_start_) / secs : 0.0;
  row["workers"] = AttachedWorkersLocked();
  row["policy_version"] = backend_->policy_version();
  row["schedule"] = ScheduleName(overlapped_ ? Schedule::kOverlapped : Schedule::kSync);
  const platform::HeapUsage heap = platform::SampleHeapUsage();
  row["heap_in_use_mb"] = heap.in_use_mb;
  row["heap_free_mb"] = heap.free_mb;
  row["rss_mb"] = heap.resident_mb;
  AddTimingLocked(secs, &row);
  diagnostics_.WriteAndReset(&row);
  timing_ = IterationTiming{};
  return row;
}

void RolloutHub::StartIterationClockLocked() {
  iteration_started_ = Clock::now();
  steps_at_iteration_start_ = env_steps_;
  process_cpu_at_iteration_start_ = ProcessCpuSeconds();
}

void RolloutHub::QueueReleasedLocked(std::vector<ReleasedAction>* released) {
  for (ReleasedAction& r : *released) {
    auto it = slots_.find(r.slot_id);
    if (it == slots_.end() || it->second.worker_id.empty()) continue;
    workers_.at(it->second.worker_id)->pending[r.slot_id] = std::move(r.action);
  }
}

// After a row: report it, place workers that joined meanwhile, send actions.
void RolloutHub::AfterIterationLocked(std::unique_lock<std::mutex>& lock, const nlohmann::json& row,
                                      const std::function<bool(const nlohmann::json&)>& on_iteration, bool* go_on) {
  lock.unlock();
  *go_on = on_iteration(row);
  lock.lock();
  StartIterationClockLocked();
  AssignSlotsLocked();
  ApplyDropsLocked(lock);
  FlushPendingLocked();
}

absl::Status RolloutHub::SyncUpdateLocked(std::unique_lock<std::mutex>& lock,
                                          const std::function<bool(const nlohmann::json&)>& on_iteration,
                                          bool* go_on) {
  ApplyDropsLocked(lock);
  std::vector<ReleasedAction> released;
  lock.unlock();
  auto metrics = backend_->Update(&released);
  lock.lock();
  if (!metrics.ok()) return metrics.status();
  auto row = IterationRowLocked(*std::move(metrics));
  if (!row.ok()) return row.status();
  QueueReleasedLocked(&released);
  AfterIterationLocked(lock, *row, on_iteration, go_on);
  return absl::OkStatus();
}

absl::Status RolloutHub::StartUpdateLocked(std::unique_lock<std::mutex>& lock) {
  ApplyDropsLocked(lock);
  std::vector<ReleasedAction> released;
  update_done_signal_ = false;
  lock.unlock();
  absl::Status st = backend_->StartUpdate(&released);
  lock.lock();
  if (!st.ok()) return st;
  update_in_flight_ = true;
  QueueReleasedLocked(&released);
  // Under this schedule a worker is idle only now (it reported, all its slots
  // are held): hand it the slots of workers that left, or the first commit
  // after their loss would find no idle worker to take them. Its new
  // assignment replaces the released actions; the snapshot holds its data.
  if (AnyUnassignedLocked()) AssignSlotsLocked();
  ApplyDropsLocked(lock);
  FlushPendingLocked();
  return absl::OkStatus();
}

absl::Status RolloutHub::FinishUpdateLocked(std::unique_lock<std::mutex>& lock,
                                            const std::function<bool(const nlohmann::json&)>& on_iteration,
                                            bool* go_on) {
  lock.unlock();
  auto metrics = backend_->FinishUpdate();
  lock.lock();
  update_in_flight_ = false;
  if (!metrics.ok()) return metrics.status();
  auto row = IterationRowLocked(*std::move(metrics));
  if (!row.ok()) return row.status();
  AfterIterationLocked(lock, *row, on_iteration, go_on);
  return absl::OkStatus();
}

absl::Status RolloutHub::Run(const std::function<bool(const nlohmann::json&)>& on_iteration) {
  std::unique_lock<std::mutex> lock(mu_);
  overlapped_ = options_.schedule == Schedule::kOverlapped && backend_->SupportsOverlap();
  if (overlapped_) {
    // Called on the update thread: no lock here (the training thread may hold
    // the trainer's mutex while it waits for ours), so a wake-up can arrive
    // just before the wait starts; the waits below are bounded by 100 ms.
    backend_->SetUpdateDoneCallback([this] {
      update_done_signal_ = true;
      hub_cv_.notify_all();
    });
  }
  const auto wait_start = Clock::now();
  // Wait for the first workers, so the first assignment spreads slots well.
  while (!stop_) {
    if (auto st = ProcessInboxesLocked(lock); !st.ok()) return st;  // hellos
    // Count only workers whose hello was processed: an attached worker whose
    // hello is still in flight would get no share of the first assignment.
    int attached = 0;
    for (const auto& [id, w] : workers_) attached += (w->attached && w->ready && !w->dropped) ? 1 : 0;
    if (attached >= options_.min_workers_to_start) break;
    if (attached > 0 && Clock::now() - wait_start > options_.start_grace) break;
    ForgetUnopenedJoinsLocked();
    hub_cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
  StartIterationClockLocked();
  absl::Status result = absl::OkStatus();
  while (!stop_) {
    CheckTimeoutsLocked();
    ApplyDropsLocked(lock);
    if (update_in_flight_ && update_done_signal_) {
      bool go_on = true;
      if (result = FinishUpdateLocked(lock, on_iteration, &go_on); !result.ok()) break;
      if (!go_on) {
        stop_reason_ = "training finished";
        break;
      }
      continue;
    }
    if (!update_in_flight_ && backend_->ReadyForUpdate()) {
      if (overlapped_) {
        if (result = StartUpdateLocked(lock); !result.ok()) break;
        continue;
      }
      bool go_on = true;
      if (result = SyncUpdateLocked(lock, on_iteration, &go_on); !result.ok()) break;
      if (!go_on) {
        stop_reason_ = "training finished";
        break;
      }
      continue;
    }
    if (!AnyAssignedLocked()) {
      // Nothing running (start, or every worker was dropped): assign as soon
      // as a worker is idle.
      if (result = ProcessInboxesLocked(lock); !result.ok()) break;
      if (AssignSlotsLocked()) StartIterationClockLocked();
      ApplyDropsLocked(lock);
      // The flag alone stays set after FinishUpdate: waking on it would
      // return at once, and this loop would spin holding mu_ (no Join could
      // ever take it). Only an update still to be committed counts.
      hub_cv_.wait_for(lock, std::chrono::milliseconds(50),
                       [&] { return stop_ || (update_in_flight_ && update_done_signal_.load()); });
      continue;
    }
    // Wait for reports; then give the others up to max_batch_delay to join the batch.
    hub_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] {
      if (stop_ || !pending_drops_.empty() || (update_in_flight_ && update_done_signal_)) return true;
      for (auto& [id, w] : workers_) {
        if (w->inbox.has_value() && !w->dropped) return true;
      }
      return false;
    });
    bool any = false;
    for (auto& [id, w] : workers_) any |= w->inbox.has_value() && !w->dropped;
    if (!any) continue;
    const auto deadline = Clock::now() + options_.max_batch_delay;
    hub_cv_.wait_until(lock, deadline, [&] {
      if (stop_) return true;
      for (auto& [id, w] : workers_) {
        if (!w->dropped && w->attached && w->awaiting_report && !w->inbox.has_value()) return false;
      }
      return true;
    });
    if (result = ProcessInboxesLocked(lock); !result.ok()) break;
  }
  if (update_in_flight_) {
    // Stopping with an update running: commit it and log its row, so the
    // final checkpoint holds it (its released actions are not sent).
    bool ignored = true;
    absl::Status st = FinishUpdateLocked(lock, on_iteration, &ignored);
    if (result.ok()) result = st;
  }
  stop_ = true;
  for (auto& [id, w] : workers_) w->cv.notify_all();
  if (overlapped_) {
    // The callback refers to this hub, which may be destroyed once Run
    // returns; clearing it waits for a call in progress on the update
    // thread (without our mutex: the backend takes the trainer's).
    lock.unlock();
    backend_->SetUpdateDoneCallback(nullptr);
  }
  return result;
}

}  // namespace e2eaff::server
