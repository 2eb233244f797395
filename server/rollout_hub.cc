#include "server/rollout_hub.h"

#include <algorithm>
#include <iostream>
#include <set>

#include "absl/strings/str_cat.h"
#include "rpc/credentials.h"
#include "rpc/echo.h"

namespace e2eaff::server {

using Clock = std::chrono::steady_clock;

RolloutHub::RolloutHub(HubOptions options, std::vector<SlotSpec> slots, PolicyBackend* backend)
    : options_(std::move(options)), backend_(backend), diagnostics_(options_.diagnostics_objects) {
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
  if (msg.has_actions()) {
    w.policy_version_sent = msg.actions().policy_version();
    w.scripted_sent = msg.actions().scripted();
  }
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
    pending_drops_.push_back(sid);
    s.state = SlotState::kUnassigned;
    s.worker_id.clear();
  }
  w.slot_ids.clear();
  w.pending.clear();
  // A report still queued belongs to slots that are gone. Left in place it
  // would never be taken (ProcessInboxesLocked skips dropped workers) and
  // the training loop's waits, which wake on any inbox, would spin with the
  // hub's mutex held: no Join, Status or stream end could take it again.
  w.inbox.reset();
  // A handler blocked in Read (the worker owes a report) must be woken by a
  // cancel; one waiting for our answer returns drop_status by itself.
  if (w.ctx != nullptr && w.awaiting_report) w.ctx->TryCancel();
  w.cv.notify_all();
  hub_cv_.notify_all();
}

grpc::Status RolloutHub::ServeStream(
    grpc::ServerContext* ctx,
    grpc::ServerReaderWriter<v1::ServerMessage, v1::WorkerMessage>* stream) {
  v1::WorkerMessage msg;
  if (!stream->Read(&msg)) {
    // Nothing arrived, or the bytes did not parse as a WorkerMessage: say so,
    // so that a client can tell a refused stream from a finished one.
    if (ctx->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled before its first message");
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        "Rollout: the first message is missing or is not a valid WorkerMessage");
  }
  Worker* w = nullptr;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = workers_.find(msg.worker_id());
    if (it == workers_.end()) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND,
                          absl::StrCat("worker_id '", rpc::EchoForError(msg.worker_id()), "' is unknown; call Join"));
    }
    w = it->second.get();
    if (w->attached || w->dropped) {
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                          absl::StrCat("worker_id '", rpc::EchoForError(msg.worker_id()), "' already has a stream"));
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
    ws.env_steps = w->env_steps;
    snap.workers.push_back(ws);
  }
  for (const auto& [sid, s] : slots_) snap.assigned_slots += s.worker_id.empty() ? 0 : 1;
  return snap;
}

v1::Assignment RolloutHub::MakeAssignmentLocked(const Worker& w) const {
  v1::Assignment a;
  a.set_assignment_version(w.assignment_version);
  a.set_task(options_.task);
  a.set_env_config_json(options_.env_config_json);
  for (const auto& [task, json] : options_.task_env_configs) {
    auto* tc = a.add_task_env_configs();
    tc->set_task(task);
    tc->set_env_config_json(json);
  }
  for (int sid : w.slot_ids) {
    const SlotSpec& spec = slots_.at(sid).spec;
    auto* es = a.add_slots();
    es->set_slot_id(spec.slot_id);
    es->set_object_id(spec.object_id);
    es->set_asset_hash(spec.asset_hash);
    es->set_seed(spec.seed);
    es->set_target_link(spec.target_link);
    es->set_scale(spec.scale);
    if (spec.task != options_.task) es->set_task(spec.task);
  }
  return a;
}

bool RolloutHub::AnyUnassignedLocked() const {
  for (const auto& [sid, s] : slots_) {
    if (s.worker_id.empty()) return true;
  }
  return false;
}

bool RolloutHub::AnyAssignedLocked() const {
  for (const auto& [sid, s] : slots_) {
    if (!s.worker_id.empty()) return true;
  }
  return false;
}

// Balances slots over the idle attached workers, keeping existing placements
// where the fair share allows, and sends a new Assignment to every worker
// whose set changed (its environments restart; their old slot ids are dropped
// from the backend so they rejoin as new slots). Returns whether any
// assignment changed.
bool RolloutHub::AssignSlotsLocked() {
  std::vector<Worker*> live;
  for (auto& [id, w] : workers_) {
    if (w->attached && w->ready && !w->dropped && !w->inbox.has_value() && !w->awaiting_report) {
      live.push_back(w.get());
    }
  }
  if (live.empty()) return false;
  const int total = static_cast<int>(slots_.size());
  std::vector<int> pool;
  for (auto& [sid, s] : slots_) {
    if (s.worker_id.empty()) pool.push_back(sid);
  }
  const int share = (total + static_cast<int>(live.size()) - 1) / static_cast<int>(live.size());
  std::set<Worker*> changed;
  // Only take slots from a worker when another idle worker has none: moving
  // slots restarts their episodes.
  const bool someone_empty = std::any_of(live.begin(), live.end(),
                                         [](Worker* w) { return w->slot_ids.empty(); });
  for (Worker* w : live) {
    const int keep = someone_empty ? std::min(share, w->capacity) : w->capacity;
    while (static_cast<int>(w->slot_ids.size()) > keep) {
      const int sid = w->slot_ids.back();
      w->slot_ids.pop_back();
      slots_[sid].worker_id.clear();
      slots_[sid].state = SlotState::kUnassigned;
      pool.push_back(sid);
      changed.insert(w);
    }
  }
  if (pool.empty() && changed.empty()) return false;
  std::sort(pool.begin(), pool.end());
  size_t next = 0;
  // Fill the emptiest workers first, up to the share, then up to capacity.
  for (int pass = 0; pass < 2 && next < pool.size(); ++pass) {
    std::sort(live.begin(), live.end(), [](Worker* a, Worker* b) {
      return a->slot_ids.size() < b->slot_ids.size();
    });
    for (Worker* w : live) {
      const int want = pass == 0 ? std::min(share, w->capacity) : w->capacity;
      while (static_cast<int>(w->slot_ids.size()) < want && next < pool.size()) {
        const int sid = pool[next++];
        w->slot_ids.push_back(sid);
        slots_[sid].worker_id = w->id;
        changed.insert(w);
      }
    }
  }
  for (Worker* w : changed) {
    std::sort(w->slot_ids.begin(), w->slot_ids.end());
    w->assignment_version = ++assignment_counter_;
    w->pending.clear();
    for (int sid : w->slot_ids) {
      slots_[sid].state = SlotState::kFresh;
      episode_any_success_[sid] = false;
      diagnostics_.ResetSlot(sid);
      pending_drops_.push_back(sid);  // a restarted environment is a new slot
    }
    v1::ServerMessage msg;
    *msg.mutable_assignment() = MakeAssignmentLocked(*w);
    SendLocked(*w, std::move(msg));
  }
  return !changed.empty();
}

void RolloutHub::ForgetUnopenedJoinsLocked() {
  const auto now = Clock::now();
  for (auto it = workers_.begin(); it != workers_.end();) {
    const Worker& w = *it->second;
    // Not attached: no ServeStream holds it, and it has no slots (those come after its hello).
    if (!w.attached && !w.dropped && now - w.last_heard > options_.worker_timeout) {
      std::cerr << "[hub] worker " << w.id << " (" << w.name << "@" << w.hostname
                << ") joined but opened no stream within " << options_.worker_timeout.count() << " ms: forgotten\n";
      it = workers_.erase(it);
    } else {
      ++it;
    }
  }
}

void RolloutHub::CheckTimeoutsLocked() {
  ForgetUnopenedJoinsLocked();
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

void RolloutHub::ApplyDropsLocked(std::unique_lock<std::mutex>& lock) {
  if (pending_drops_.empty()) return;
  std::vector<int> drops;
  drops.swap(pending_drops_);
  lock.unlock();
  backend_->DropSlots(drops);
  lock.lock();
}

// Checks the whole message against the worker's slots before anything of it
// is used; drops the worker (with a status naming the field) when invalid.
bool RolloutHub::ValidateInboxLocked(Worker& w, const v1::WorkerStep& step) {
  auto reject = [&](grpc::StatusCode code, const std::string& why) {
    DropWorkerLocked(w, grpc::Status(code, why));
    return false;
  };
  if (w.assignment_version == 0) {
    if (step.envs_size() != 0) {
      return reject(grpc::StatusCode::FAILED_PRECONDITION,
                    "reports environments before any assignment");
    }
    w.ready = true;
    return true;  // hello
  }
  if (step.assignment_version() != w.assignment_version) {
    return reject(grpc::StatusCode::FAILED_PRECONDITION,
                  absl::StrCat("assignment_version ", step.assignment_version(),
                               " is stale; current is ", w.assignment_version));
  }
  std::set<int> expected;
  bool expects_outcomes = false;
  for (int sid : w.slot_ids) {
    const Slot& s = slots_.at(sid);
    if (s.state == SlotState::kFresh || s.state == SlotState::kInFlight) expected.insert(sid);
    expects_outcomes |= s.state == SlotState::kInFlight;
  }
  if (expects_outcomes && step.policy_version() != w.policy_version_sent) {
    return reject(grpc::StatusCode::FAILED_PRECONDITION,
                  absl::StrCat("policy_version ", step.policy_version(),
                               " does not match the actions sent (", w.policy_version_sent, ")"));
  }
  std::set<int> seen;
  for (int i = 0; i < step.envs_size(); ++i) {
    const v1::EnvStep& e = step.envs(i);
    if (auto st = ValidateEnvStep(e, options_.limits, i); !st.ok()) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT, std::string(st.message()));
    }
    if (expected.count(e.slot_id()) == 0) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].slot_id ", e.slot_id(),
                                 " was not expected to report (not assigned to ", w.id,
                                 " or not sent an action)"));
    }
    if (!seen.insert(e.slot_id()).second) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].slot_id ", e.slot_id(), " appears twice"));
    }
    const SlotState state = slots_.at(e.slot_id()).state;
    if (state == SlotState::kFresh && e.has_outcome()) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "] is a first report but has_outcome is set"));
    }
    if (state == SlotState::kInFlight && !e.has_outcome()) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "] was sent an action but reports no outcome"));
    }
    if (state == SlotState::kInFlight && (e.scripted_action_size() > 0) != w.scripted_sent) {
      return reject(grpc::StatusCode::INVALID_ARGUMENT,
                    absl::StrCat("envs[", i, "].scripted_action: ", w.scripted_sent
                                                                     ? "scripted actions were asked for but none reported"
                                                                     : "reported but no scripted actions were asked for"));
    }
  }
  if (seen.size() != expected.size()) {
    for (int sid : expected) {
      if (seen.count(sid) == 0) {
        return reject(grpc::StatusCode::INVALID_ARGUMENT,
                      absl::StrCat("slot ", sid, " was sent an action but did not report"));
      }
    }
  }
  return true;
}

void RolloutHub::FlushPendingLocked() {
  const int dim = backend_->action_dim();
  const int64_t version = backend_->policy_version();
  const bool scripted = backend_->ScriptedActing();
  const float script_share = scripted ? backend_->ScriptAppliedShare() : 0.f;
  for (auto& [id, w] : workers_) {
    if (w->dropped || !w->attached || w->awaiting_report || w->inbox.has_value() ||
        w->pending.empty()) {
      continue;
    }
    v1::ServerMessage msg;
    v1::Actions* act = msg.mutable_actions();
    act->set_policy_version(version);
    act->set_scripted(scripted);
    act->set_script_applied_share(script_share);
    for (auto& [sid, a] : w->pending) {
      act->add_slot_ids(sid);
      for (float v : a) act->mutable_actions()->add_values(v);
      slots_[sid].state = SlotState::kInFlight;
    }
    act->mutable_actions()->add_shape(act->slot_ids_size());
    act->mutable_actions()->add_shape(dim);
    w->pending.clear();
    SendLocked(*w, std::move(msg));
  }
}

absl::Status RolloutHub::ProcessInboxesLocked(std::unique_lock<std::mutex>& lock) {
  // The messages live here for the whole backend call: reports point into them.
  std::vector<v1::WorkerStep> batch;
  std::vector<Worker*> owners;
  for (auto& [id, w] : workers_) {
    if (!w->inbox.has_value() || w->dropped) continue;
    v1::WorkerStep step = std::move(*w->inbox);
    w->inbox.reset();
    if (!ValidateInboxLocked(*w, step)) continue;
    timing_.worker_physics_seconds += step.physics_seconds();
    timing_.worker_cpu_seconds += step.cpu_seconds();
    batch.push_back(std::move(step));
    owners.push_back(w.get());
  }
  std::vector<SlotReport> reports;
  for (size_t j = 0; j < batch.size(); ++j) {
    for (const v1::EnvStep& e : batch[j].envs()) {
      SlotReport r;
      r.slot_id = e.slot_id();
      r.object_index = slots_.at(e.slot_id()).spec.object_index;
      r.step = &e;
      reports.push_back(r);
      if (e.has_outcome()) {
        ++env_steps_;
        ++owners[j]->env_steps;
        CountEpisodeLocked(e);
      }
    }
  }
  if (!reports.empty()) {
    ApplyDropsLocked(lock);
    std::vector<Decision> decisions;
    lock.unlock();
    const auto act_start = Clock::now();
    absl::Status st = backend_->Process(reports, &decisions);
    const double act_s = std::chrono::duration<double>(Clock::now() - act_start).count();
    lock.lock();
    if (!st.ok()) return st;
    ++timing_.inference_calls;
    timing_.inference_reports += static_cast<int64_t>(reports.size());
    timing_.inference_seconds += act_s;
    timing_.inference_latency_s.push_back(act_s);
    if (options_.on_inference) options_.on_inference(act_s);
    if (decisions.size() != reports.size()) {
      return absl::InternalError("backend returned a decision count different from the reports");
    }
    for (size_t i = 0; i < reports.size(); ++i) {
      auto it = slots_.find(reports[i].slot_id);
      Slot& s = it->second;
      if (s.worker_id.empty()) continue;  // its worker was dropped meanwhile
      Worker& w = *workers_.at(s.worker_id);
      if (decisions[i].acted) {
        w.pending[s.spec.slot_id] = std::move(decisions[i].action);
      } else {
        s.state = SlotState::kHeld;
      }
    }
  }
  FlushPendingLocked();
  return absl::OkStatus();
}

// Episodes that ended in this iteration, as the training loop saw them:
// success at the final step (what the success EMA uses) and at any step (the
// evaluation criterion of method.md §10), without the EMA's lag.
void RolloutHub::CountEpisodeLocked(const v1::EnvStep& e) {
  diagnostics_.Add(e.slot_id(), slots_.at(e.slot_id()).spec.object_index, e);
  auto& any = episode_any_success_[e.slot_id()];
  any = any || e.success();
  if (!e.done()) return;
  if (e.episode_from_demo()) {  // counted apart by diagnostics_
    any = false;
    return;
  }
  ++timing_.episodes;
  timing_.episodes_final_success += e.success() ? 1 : 0;
  timing_.episodes_any_success += any ? 1 : 0;
  any = false;
}

}  // namespace e2eaff::server
