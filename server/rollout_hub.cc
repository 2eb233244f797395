#include "server/rollout_hub.h"

#include <algorithm>
#include <iostream>
#include <set>

#include "absl/strings/str_cat.h"
#include "rpc/credentials.h"

namespace e2eaff::server {

using Clock = std::chrono::steady_clock;

RolloutHub::RolloutHub(HubOptions options, std::vector<SlotSpec> slots, PolicyBackend* backend)
    : options_(std::move(options)), backend_(backend) {
  for (auto& spec : slots) {
    Slot s;
    s.spec = spec;
    slots_.emplace(spec.slot_id, std::move(s));
  }
}

RolloutHub::~RolloutHub() { RequestStop("server shutting down"); }

void RolloutHub::set_start_iteration(int64_t iteration, int64_t env_steps) {
  std::lock_guard<std::mutex> lock(mu_);
  iteration_ = iteration;
  env_steps_ = env_steps;
}

absl::StatusOr<v1::JoinResponse> RolloutHub::Join(const v1::JoinRequest& req,
                                                  const std::string& peer) {
  if (req.protocol_version() != v1::PROTOCOL_VERSION_1) {
    return absl::FailedPreconditionError(absl::StrCat(
        "protocol_version ", req.protocol_version(), " is not supported; server speaks 1"));
  }
  if (req.max_environments() < 1 || req.max_environments() > 1024) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_environments = ", req.max_environments(), " outside [1, 1024]"));
  }
  if (req.worker_name().size() > 128) return absl::InvalidArgumentError("worker_name longer than 128 bytes");
  if (req.hostname().size() > 256) return absl::InvalidArgumentError("hostname longer than 256 bytes");
  std::lock_guard<std::mutex> lock(mu_);
  auto w = std::make_unique<Worker>();
  w->id = absl::StrCat("w", next_worker_++);
  w->name = req.worker_name();
  w->hostname = req.hostname().empty() ? peer : req.hostname();
  w->capacity = std::min(req.max_environments(), options_.max_slots_per_worker);
  w->last_heard = Clock::now();
  v1::JoinResponse resp;
  resp.set_worker_id(w->id);
  resp.mutable_assignment()->set_task(options_.task);
  resp.mutable_assignment()->set_env_config_json(options_.env_config_json);
  std::cerr << "[hub] worker " << w->id << " joined (" << w->name << "@" << w->hostname
            << ", capacity " << w->capacity << ")\n";
  workers_.emplace(w->id, std::move(w));
  return resp;
}

void RolloutHub::SendLocked(Worker& w, v1::ServerMessage msg) {
  if (msg.has_actions()) w.policy_version_sent = msg.actions().policy_version();
  w.outbox.push_back(std::move(msg));
  w.awaiting_report = true;
  w.last_sent = Clock::now();
  w.cv.notify_all();
}

void RolloutHub::DropWorkerLocked(Worker& w, grpc::Status why) {
  if (w.dropped) return;
  w.dropped = true;
  w.drop_status = why;
  std::cerr << "[hub] dropping worker " << w.id << ": " << why.error_message() << "\n";
  for (int sid : w.slot_ids) {
    auto it = slots_.find(sid);
    if (it == slots_.end()) continue;
    Slot& s = it->second;
    if (s.participating) pending_drops_.push_back(sid);
    s.state = SlotState::kUnassigned;
    s.worker_id.clear();
    s.participating = false;
    s.closed = 0;
  }
  w.slot_ids.clear();
  if (w.ctx != nullptr) w.ctx->TryCancel();
  w.cv.notify_all();
  hub_cv_.notify_all();
}

grpc::Status RolloutHub::ServeStream(
    grpc::ServerContext* ctx,
    grpc::ServerReaderWriter<v1::ServerMessage, v1::WorkerMessage>* stream) {
  v1::WorkerMessage msg;
  if (!stream->Read(&msg)) return grpc::Status::OK;
  Worker* w = nullptr;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = workers_.find(msg.worker_id());
    if (it == workers_.end()) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND,
                          absl::StrCat("worker_id '", msg.worker_id(), "' is unknown; call Join"));
    }
    w = it->second.get();
    if (w->attached || w->dropped) {
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                          absl::StrCat("worker_id '", msg.worker_id(), "' already has a stream"));
    }
    w->attached = true;
    w->ctx = ctx;
    hub_cv_.notify_all();
  }
  grpc::Status result = grpc::Status::OK;
  while (true) {
    std::unique_lock<std::mutex> lock(mu_);
    if (w->dropped) {
      result = w->drop_status;
      break;
    }
    if (msg.worker_id() != w->id) {
      DropWorkerLocked(*w, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                        "worker_id changed within a stream"));
      continue;
    }
    if (!msg.has_step()) {
      DropWorkerLocked(*w, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                        "WorkerMessage carries no step"));
      continue;
    }
    w->inbox = msg.step();
    w->awaiting_report = false;
    w->last_heard = Clock::now();
    hub_cv_.notify_all();
    w->cv.wait(lock, [&] { return !w->outbox.empty() || w->dropped || stop_; });
    if (w->dropped) continue;
    if (w->outbox.empty() && stop_) {
      v1::ServerMessage stop;
      stop.mutable_stop()->set_reason(stop_reason_);
      lock.unlock();
      stream->Write(stop);
      lock.lock();
      break;
    }
    v1::ServerMessage out = std::move(w->outbox.front());
    w->outbox.pop_front();
    const bool is_stop = out.has_stop();
    lock.unlock();
    const bool wrote = stream->Write(out);
    if (is_stop) break;
    if (!wrote || !stream->Read(&msg)) {
      lock.lock();
      DropWorkerLocked(*w, grpc::Status(grpc::StatusCode::UNAVAILABLE, "stream closed by worker"));
      result = grpc::Status::OK;
      break;
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (!w->dropped) DropWorkerLocked(*w, grpc::Status(grpc::StatusCode::CANCELLED, "stream ended"));
  w->ctx = nullptr;
  w->attached = false;
  const std::string id = w->id;
  workers_.erase(id);
  hub_cv_.notify_all();
  return result;
}

void RolloutHub::RequestStop(const std::string& reason) {
  std::lock_guard<std::mutex> lock(mu_);
  if (stop_) return;
  stop_ = true;
  stop_reason_ = reason;
  for (auto& [id, w] : workers_) w->cv.notify_all();
  hub_cv_.notify_all();
}

int RolloutHub::AttachedWorkersLocked() const {
  int n = 0;
  for (const auto& [id, w] : workers_) n += (w->attached && !w->dropped) ? 1 : 0;
  return n;
}

HubSnapshot RolloutHub::Snapshot() const {
  std::lock_guard<std::mutex> lock(mu_);
  HubSnapshot snap;
  snap.iteration = iteration_;
  snap.env_steps = env_steps_;
  const auto now = Clock::now();
  for (const auto& [id, w] : workers_) {
    if (w->dropped) continue;
    WorkerSnapshot ws;
    ws.id = w->id;
    ws.name = w->name;
    ws.hostname = w->hostname;
    ws.slots = static_cast<int>(w->slot_ids.size());
    ws.attached = w->attached;
    ws.seconds_since_heard = std::chrono::duration<double>(now - w->last_heard).count();
    snap.workers.push_back(ws);
  }
  for (const auto& [sid, s] : slots_) snap.participating_slots += s.participating ? 1 : 0;
  return snap;
}

v1::Assignment RolloutHub::MakeAssignmentLocked(const Worker& w) const {
  v1::Assignment a;
  a.set_assignment_version(w.assignment_version);
  a.set_task(options_.task);
  a.set_env_config_json(options_.env_config_json);
  for (int sid : w.slot_ids) {
    const SlotSpec& spec = slots_.at(sid).spec;
    auto* es = a.add_slots();
    es->set_slot_id(spec.slot_id);
    es->set_object_id(spec.object_id);
    es->set_asset_hash(spec.asset_hash);
    es->set_seed(spec.seed);
  }
  return a;
}

// Balances slots over the attached workers, keeping existing placements where
// the fair share allows, and sends a new Assignment to every worker whose set
// changed. Called only at iteration boundaries, when no worker owes a report.
void RolloutHub::AssignSlotsLocked() {
  std::vector<Worker*> live;
  for (auto& [id, w] : workers_) {
    if (w->attached && !w->dropped && !w->inbox.has_value() && !w->awaiting_report) {
      live.push_back(w.get());
    }
  }
  if (live.empty()) return;
  const int total = static_cast<int>(slots_.size());
  std::vector<int> pool;
  for (auto& [sid, s] : slots_) {
    if (s.state == SlotState::kUnassigned || workers_.count(s.worker_id) == 0) {
      s.state = SlotState::kUnassigned;
      pool.push_back(sid);
    }
  }
  const int share = (total + static_cast<int>(live.size()) - 1) / static_cast<int>(live.size());
  std::set<Worker*> changed;
  for (Worker* w : live) {
    const int keep = std::min<int>({share, w->capacity, static_cast<int>(w->slot_ids.size())});
    while (static_cast<int>(w->slot_ids.size()) > keep) {
      int sid = w->slot_ids.back();
      w->slot_ids.pop_back();
      slots_[sid].state = SlotState::kUnassigned;
      slots_[sid].worker_id.clear();
      pool.push_back(sid);
      changed.insert(w);
    }
  }
  std::sort(pool.begin(), pool.end());
  size_t next = 0;
  for (Worker* w : live) {
    const int want = std::min(share, w->capacity);
    while (static_cast<int>(w->slot_ids.size()) < want && next < pool.size()) {
      int sid = pool[next++];
      w->slot_ids.push_back(sid);
      slots_[sid].worker_id = w->id;
      changed.insert(w);
    }
  }
  for (Worker* w : live) {
    if (w->assignment_pending && !w->slot_ids.empty()) changed.insert(w);
  }
  for (Worker* w : changed) {
    std::sort(w->slot_ids.begin(), w->slot_ids.end());
    w->assignment_version = ++assignment_counter_;
    w->assignment_pending = false;
    for (int sid : w->slot_ids) {
      Slot& s = slots_[sid];
      s.state = SlotState::kAwaitingReset;
      s.closed = 0;
      s.held_needs_reset = false;
    }
    v1::ServerMessage msg;
    *msg.mutable_assignment() = MakeAssignmentLocked(*w);
    SendLocked(*w, std::move(msg));
  }
  for (auto& [sid, s] : slots_) {
    s.participating = s.state != SlotState::kUnassigned;
  }
}

bool RolloutHub::IterationCompleteLocked() const {
  int participating = 0;
  for (const auto& [sid, s] : slots_) {
    if (!s.participating) continue;
    ++participating;
    if (s.state != SlotState::kHeld) return false;
  }
  return participating > 0;
}

void RolloutHub::CheckTimeoutsLocked() {
  const auto now = Clock::now();
  for (auto& [id, w] : workers_) {
    if (w->dropped || !w->attached || !w->awaiting_report) continue;
    if (now - w->last_sent > options_.worker_timeout) {
      DropWorkerLocked(*w, grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                                        absl::StrCat("no report within ",
                                                     options_.worker_timeout.count(), " ms")));
    }
  }
}

absl::Status RolloutHub::ApplyDropsLocked(std::unique_lock<std::mutex>& lock) {
  if (pending_drops_.empty()) return absl::OkStatus();
  std::vector<int> drops;
  drops.swap(pending_drops_);
  lock.unlock();
  for (int sid : drops) backend_->DropSlot(sid);
  lock.lock();
  return absl::OkStatus();
}

absl::Status RolloutHub::HandleInboxLocked(Worker& w, const v1::WorkerStep& step,
                                           std::vector<SlotReport>* reports,
                                           std::vector<int>* resets) {
  auto reject = [&](grpc::StatusCode code, const std::string& why) {
    DropWorkerLocked(w, grpc::Status(code, why));
    return absl::OkStatus();
  };
  if (w.slot_ids.empty() || w.assignment_version == 0) {
    // Hello (or a worker without slots): it waits for the next boundary.
    w.awaiting_report = false;
    return absl::OkStatus();
  }
  if (step.assignment_version() != w.assignment_version) {
    return reject(grpc::StatusCode::FAILED_PRECONDITION,
                  absl::StrCat("assignment_version ", step.assignment_version(),
                               " is stale; current is ", w.assignment_version));
  }
  if (step.policy_version() != 0 && step.policy_version() != w.policy_version_sent) {
    return reject(grpc::StatusCode::FAILED_PRECONDITION,
                  absl::StrCat("policy_version ", step.policy_version(),
                               " does not match the actions sent (", w.policy_version_sent, ")"));
  }
  std::set<int> owned(w.slot_ids.begin(), w.slot_ids.end());
  std::set<int> seen;
  for (int i = 0; i < step.envs_size(); ++i) {
    const v1::EnvStep& e = step.envs(i);
    if (auto st = ValidateEnvStep(e, options_.limits, i); !st.ok()) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT, std::string(st.message()));
    }
    if (owned.count(e.slot_id()) == 0) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].slot_id ", e.slot_id(), " is not assigned to ", w.id));
    }
    if (!seen.insert(e.slot_id()).second) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].slot_id ", e.slot_id(), " appears twice"));
    }
    const Slot& s = slots_.at(e.slot_id());
    if (s.state == SlotState::kHeld) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].slot_id ", e.slot_id(), " was not sent an action"));
    }
    if (s.state == SlotState::kAwaitingReset && e.episode_step() != 0) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "] of a reset slot has episode_step ",
                                 e.episode_step(), ", expected 0"));
    }
    if (s.state == SlotState::kActive && e.episode_step() == 0) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "] reports a reset that was not asked for"));
    }
  }
  // Every slot that was sent something must report.
  for (int sid : w.slot_ids) {
    const Slot& s = slots_.at(sid);
    if (s.state != SlotState::kHeld && seen.count(sid) == 0) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("slot ", sid, " was sent an action but did not report"));
    }
  }
  // Valid: only now does anything touch learning state.
  for (int i = 0; i < step.envs_size(); ++i) {
    const v1::EnvStep& e = step.envs(i);
    Slot& s = slots_.at(e.slot_id());
    SlotReport r;
    r.step = &e;
    r.slot_id = e.slot_id();
    r.object_index = s.spec.object_index;
    if (s.state == SlotState::kAwaitingReset) {
      s.state = SlotState::kActive;
      r.opens_transition = true;
    } else {
      r.closes_transition = true;
      ++s.closed;
      ++env_steps_;
      if (s.closed >= options_.horizon) {
        s.state = SlotState::kHeld;
        s.held = e;
        s.held_needs_reset = e.done();
      } else if (e.done()) {
        s.state = SlotState::kAwaitingReset;
        resets->push_back(e.slot_id());
      } else {
        r.opens_transition = true;
      }
    }
    reports->push_back(r);
  }
  return absl::OkStatus();
}

void RolloutHub::SendActionsLocked(const std::vector<SlotReport>& reports,
                                   const std::vector<std::vector<float>>& actions,
                                   const std::vector<int>& resets) {
  std::map<std::string, v1::ServerMessage> per_worker;
  const int64_t version = backend_->policy_version();
  const int dim = backend_->action_dim();
  size_t k = 0;
  for (const SlotReport& r : reports) {
    if (!r.opens_transition) continue;
    const std::vector<float>& a = actions[k++];
    const Slot& s = slots_.at(r.slot_id);
    if (s.worker_id.empty()) continue;  // dropped meanwhile
    v1::Actions* act = per_worker[s.worker_id].mutable_actions();
    act->add_slot_ids(r.slot_id);
    for (float v : a) act->mutable_actions()->add_values(v);
  }
  for (int sid : resets) {
    const Slot& s = slots_.at(sid);
    if (s.worker_id.empty()) continue;
    per_worker[s.worker_id].mutable_actions()->add_reset_slot_ids(sid);
  }
  for (auto& [wid, msg] : per_worker) {
    auto it = workers_.find(wid);
    if (it == workers_.end() || it->second->dropped) continue;
    v1::Actions* act = msg.mutable_actions();
    act->set_policy_version(version);
    act->mutable_actions()->add_shape(act->slot_ids_size());
    act->mutable_actions()->add_shape(dim);
    SendLocked(*it->second, std::move(msg));
  }
}

absl::Status RolloutHub::ProcessInboxesLocked(std::unique_lock<std::mutex>& lock) {
  // The messages live here for the whole backend call: reports point into them.
  std::vector<v1::WorkerStep> batch;
  std::vector<Worker*> owners;
  for (auto& [id, w] : workers_) {
    if (!w->inbox.has_value() || w->dropped) continue;
    batch.push_back(std::move(*w->inbox));
    owners.push_back(w.get());
    w->inbox.reset();
  }
  std::vector<SlotReport> reports;
  std::vector<int> resets;
  for (size_t j = 0; j < batch.size(); ++j) {
    const size_t before = reports.size();
    const size_t resets_before = resets.size();
    if (auto st = HandleInboxLocked(*owners[j], batch[j], &reports, &resets); !st.ok()) return st;
    if (owners[j]->dropped) {  // rejected: nothing of it may be used
      reports.resize(before);
      resets.resize(resets_before);
    }
  }
  if (reports.empty() && resets.empty()) return absl::OkStatus();
  std::vector<std::vector<float>> actions;
  lock.unlock();
  absl::Status st = backend_->Process(reports, &actions);
  lock.lock();
  if (!st.ok()) return st;
  SendActionsLocked(reports, actions, resets);
  return absl::OkStatus();
}

absl::Status RolloutHub::ReleaseHeldLocked(std::unique_lock<std::mutex>& lock) {
  std::vector<v1::EnvStep> held;
  std::vector<int> held_ids;
  std::vector<int> resets;
  for (auto& [sid, s] : slots_) {
    if (!s.participating || s.state != SlotState::kHeld) continue;
    s.closed = 0;
    if (s.held_needs_reset) {
      s.state = SlotState::kAwaitingReset;
      s.held_needs_reset = false;
      resets.push_back(sid);
    } else {
      s.state = SlotState::kActive;
      held.push_back(s.held);
      held_ids.push_back(sid);
    }
  }
  std::vector<SlotReport> reports;
  for (size_t i = 0; i < held.size(); ++i) {
    SlotReport r;
    r.slot_id = held_ids[i];
    r.object_index = slots_.at(held_ids[i]).spec.object_index;
    r.step = &held[i];
    r.opens_transition = true;
    reports.push_back(r);
  }
  std::vector<std::vector<float>> actions;
  if (!reports.empty()) {
    lock.unlock();
    absl::Status st = backend_->Process(reports, &actions);
    lock.lock();
    if (!st.ok()) return st;
  }
  SendActionsLocked(reports, actions, resets);
  return absl::OkStatus();
}

absl::Status RolloutHub::Run(const std::function<bool(const nlohmann::json&)>& on_iteration) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto wait_start = Clock::now();
  // Wait for the first workers, so the first assignment spreads slots well.
  while (!stop_) {
    const int attached = AttachedWorkersLocked();
    if (attached >= options_.min_workers_to_start) break;
    if (attached > 0 && Clock::now() - wait_start > options_.start_grace) break;
    hub_cv_.wait_for(lock, std::chrono::milliseconds(100));
  }
  bool have_iteration = false;
  auto iteration_started = Clock::now();
  int64_t steps_at_start = env_steps_;
  while (!stop_) {
    if (auto st = ApplyDropsLocked(lock); !st.ok()) return st;
    if (!have_iteration) {
      // No participating slots: start one as soon as a worker is idle.
      if (auto st = ProcessInboxesLocked(lock); !st.ok()) return st;  // hellos
      AssignSlotsLocked();
      have_iteration = std::any_of(slots_.begin(), slots_.end(),
                                   [](const auto& kv) { return kv.second.participating; });
      if (!have_iteration) {
        hub_cv_.wait_for(lock, std::chrono::milliseconds(100));
        continue;
      }
      iteration_started = Clock::now();
      steps_at_start = env_steps_;
    }
    if (IterationCompleteLocked()) {
      lock.unlock();
      auto metrics = backend_->Update();
      lock.lock();
      if (!metrics.ok()) return metrics.status();
      ++iteration_;
      const double secs = std::chrono::duration<double>(Clock::now() - iteration_started).count();
      nlohmann::json row = *metrics;
      row["iteration"] = iteration_;
      row["env_steps"] = env_steps_;
      row["iteration_seconds"] = secs;
      row["env_steps_per_s"] = secs > 0 ? (env_steps_ - steps_at_start) / secs : 0.0;
      row["workers"] = AttachedWorkersLocked();
      row["policy_version"] = backend_->policy_version();
      lock.unlock();
      const bool go_on = on_iteration(row);
      lock.lock();
      if (!go_on) break;
      iteration_started = Clock::now();
      steps_at_start = env_steps_;
      if (auto st = ApplyDropsLocked(lock); !st.ok()) return st;
      AssignSlotsLocked();
      if (auto st = ReleaseHeldLocked(lock); !st.ok()) return st;
      have_iteration = std::any_of(slots_.begin(), slots_.end(),
                                   [](const auto& kv) { return kv.second.participating; });
      continue;
    }
    if (std::none_of(slots_.begin(), slots_.end(),
                     [](const auto& kv) { return kv.second.participating; })) {
      have_iteration = false;  // every participating worker was dropped
      continue;
    }
    // Wait for reports; then give the others up to max_batch_delay to join the batch.
    hub_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] {
      if (stop_ || !pending_drops_.empty()) return true;
      for (auto& [id, w] : workers_) {
        if (w->inbox.has_value()) return true;
      }
      return false;
    });
    CheckTimeoutsLocked();
    bool any = false;
    for (auto& [id, w] : workers_) any |= w->inbox.has_value();
    if (!any) continue;
    const auto deadline = Clock::now() + options_.max_batch_delay;
    hub_cv_.wait_until(lock, deadline, [&] {
      if (stop_) return true;
      for (auto& [id, w] : workers_) {
        if (!w->dropped && w->attached && w->awaiting_report && !w->inbox.has_value()) return false;
      }
      return true;
    });
    if (auto st = ProcessInboxesLocked(lock); !st.ok()) return st;
  }
  stop_ = true;
  for (auto& [id, w] : workers_) w->cv.notify_all();
  return absl::OkStatus();
}

}  // namespace e2eaff::server
