// The rollout hub: joins workers, assigns environment slots to them, runs the
// per-worker rollout streams and the PPO iteration schedule (sync or
// overlapped: server/rollout_schedule.cc), and batches every worker's
// environment reports into one PolicyBackend call (SEED RL's central batched
// inference).
//
// Protocol per worker (strict ping-pong): after Join the worker opens the
// Rollout stream and sends one empty WorkerStep (hello). For every WorkerStep
// the hub answers with exactly one ServerMessage: Actions for a subset of the
// worker's slots (the worker steps only those, and reports exactly those), a
// new Assignment (the worker rebuilds all its environments and reports their
// first observations), or Stop. A slot whose horizon is complete is held (no
// action) until the iteration's update; its released action then goes out
// with the worker's next message. Workers reset an environment themselves when
// its episode ends.
//
// Iterations: the backend decides when every recording slot is held; the hub
// then runs the update (sync: PolicyBackend::Update(), the workers wait;
// overlapped: StartUpdate() releases the held slots at once and the update
// runs while they collect, see rollout_schedule.cc), assigns unassigned slots
// (e.g. of a worker that died, or to a worker that joined mid-iteration) and
// sends the released actions. A worker whose stream breaks, that sends an invalid
// message (it is answered INVALID_ARGUMENT / FAILED_PRECONDITION naming the
// field), or that does not answer within `worker_timeout` is dropped: its
// slots' partial segments are discarded (PolicyBackend::DropSlots) and the
// iteration completes with the others. Nothing of an invalid message reaches
// the backend. A Join not followed by its Rollout stream within
// `worker_timeout` (the reply lost, the caller gone) is forgotten: it would
// otherwise stay in Status forever, one entry per failed attempt; a stream
// that comes later for it is answered NOT_FOUND, and the worker joins again.
//
// Threading: Join/ServeStream run on gRPC threads; Run() is the single
// training thread, the only caller of the backend. Thread-safe.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/sync_stream.h>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "e2eaff/v1/learner.grpc.pb.h"
#include "server/episode_diagnostics.h"
#include "server/policy_backend.h"
#include "server/step_validation.h"

namespace e2eaff::server {

struct SlotSpec {
  int slot_id = 0;
  int object_index = 0;
  std::string object_id;
  std::string asset_hash;
  std::string target_link;
  float scale = 0;
  uint64_t seed = 0;
  v1::Task task = v1::TASK_UNSPECIFIED;  // multi-task runs; UNSPECIFIED = HubOptions::task
};

enum class Schedule { kSync, kOverlapped };
const char* ScheduleName(Schedule s);
absl::StatusOr<Schedule> ParseSchedule(const std::string& name);  // "sync" | "overlapped"

struct HubOptions {
  v1::Task task = v1::TASK_UNSPECIFIED;
  // Overlapped needs a backend that supports it (training); others run sync.
  Schedule schedule = Schedule::kOverlapped;
  std::string env_config_json;  // sent to workers in every Assignment
  std::map<v1::Task, std::string> task_env_configs;  // multi-task runs: the other tasks' specs
  int horizon = 16;
  int max_slots_per_worker = 1024;
  std::chrono::milliseconds max_batch_delay{20};
  std::chrono::milliseconds worker_timeout{60000};
  // The first iteration starts once this many workers are attached, or once
  // start_grace has passed with at least one attached.
  int min_workers_to_start = 1;
  std::chrono::milliseconds start_grace{10000};
  StepLimits limits;
  // By object index (SlotSpec::object_index): id and handle kind, for the
  // rows' episode diagnostics (server/episode_diagnostics.h).
  std::vector<DiagnosticsObject> diagnostics_objects;
  // Called with each inference call's latency in seconds (the server's
  // /metrics histogram); runs on the hub's thread with its lock held, so it
  // must be cheap and must not call back into the hub. May be empty.
  std::function<void(double)> on_inference;
};

struct WorkerSnapshot {
  std::string id, name, hostname;
  int slots = 0;
  double seconds_since_heard = 0;
  bool attached = false;
  int64_t env_steps = 0;  // environment steps this worker reported since it joined
};

struct HubSnapshot {
  int64_t iteration = 0;
  int64_t env_steps = 0;
  std::vector<WorkerSnapshot> workers;
  int assigned_slots = 0;
};

class RolloutHub {
 public:
  RolloutHub(HubOptions options, std::vector<SlotSpec> slots, PolicyBackend* backend);
  ~RolloutHub();

  // gRPC side.
  absl::StatusOr<v1::JoinResponse> Join(const v1::JoinRequest& request, const std::string& peer);
  grpc::Status ServeStream(
      grpc::ServerContext* ctx,
      grpc::ServerReaderWriter<v1::ServerMessage, v1::WorkerMessage>* stream);

  // Training side. Runs iterations until `on_iteration` returns false or
  // RequestStop() is called. `on_iteration` gets each iteration's metrics.
  absl::Status Run(const std::function<bool(const nlohmann::json&)>& on_iteration);
  void RequestStop(const std::string& reason);

  HubSnapshot Snapshot() const;
  void set_start_iteration(int64_t iteration, int64_t env_steps);

 private:
  enum class SlotState { kUnassigned, kFresh, kInFlight, kHeld };
  struct Slot {
    SlotSpec spec;
    SlotState state = SlotState::kUnassigned;
    std::string worker_id;
  };
  struct Worker {
    std::string id, name, hostname;
    int capacity = 0;
    std::vector<int> slot_ids;
    int64_t assignment_version = 0;
    bool attached = false;
    bool ready = false;              // its hello was processed: may get slots
    bool awaiting_report = false;    // we answered; the worker owes a report
    std::optional<v1::WorkerStep> inbox;
    std::deque<v1::ServerMessage> outbox;
    std::map<int, std::vector<float>> pending;  // actions not yet sent
    std::chrono::steady_clock::time_point last_heard;
    std::chrono::steady_clock::time_point last_sent;
    grpc::ServerContext* ctx = nullptr;
    bool dropped = false;
    grpc::Status drop_status;
    int64_t env_steps = 0;  // steps with an outcome it reported
    int64_t policy_version_sent = 0;
    bool scripted_sent = false;  // the last Actions asked for scripted actions
    std::condition_variable cv;
  };

  void DropWorkerLocked(Worker& w, grpc::Status why);
  bool AssignSlotsLocked();
  v1::Assignment MakeAssignmentLocked(const Worker& w) const;
  void CheckTimeoutsLocked();
  void ForgetUnopenedJoinsLocked();
  void SendLocked(Worker& w, v1::ServerMessage msg);
  void FlushPendingLocked();
  void ApplyDropsLocked(std::unique_lock<std::mutex>& lock);
  bool ValidateInboxLocked(Worker& w, const v1::WorkerStep& step);
  absl::Status ProcessInboxesLocked(std::unique_lock<std::mutex>& lock);
  // The schedule (rollout_schedule.cc).
  absl::Status SyncUpdateLocked(std::unique_lock<std::mutex>& lock,
                                const std::function<bool(const nlohmann::json&)>& on_iteration, bool* go_on);
  absl::Status StartUpdateLocked(std::unique_lock<std::mutex>& lock);
  absl::Status FinishUpdateLocked(std::unique_lock<std::mutex>& lock,
                                  const std::function<bool(const nlohmann::json&)>& on_iteration, bool* go_on);
  absl::StatusOr<nlohmann::json> IterationRowLocked(nlohmann::json metrics);
  void AfterIterationLocked(std::unique_lock<std::mutex>& lock, const nlohmann::json& row,
                            const std::function<bool(const nlohmann::json&)>& on_iteration, bool* go_on);
  void QueueReleasedLocked(std::vector<ReleasedAction>* released);
  void StartIterationClockLocked();
  int AttachedWorkersLocked() const;
  bool AnyAssignedLocked() const;
  bool AnyUnassignedLocked() const;
  void AddTimingLocked(double iteration_s, nlohmann::json* row) const;
  void CountEpisodeLocked(const v1::EnvStep& e);

  HubOptions options_;
  PolicyBackend* backend_;
  mutable std::mutex mu_;
  std::condition_variable hub_cv_;
  std::map<int, Slot> slots_;
  std::map<std::string, std::unique_ptr<Worker>> workers_;
  int64_t next_worker_ = 1;
  int64_t assignment_counter_ = 0;
  int64_t iteration_ = 0;
  int64_t env_steps_ = 0;
  std::vector<int> pending_drops_;
  std::chrono::steady_clock::time_point iteration_started_;
  int64_t steps_at_iteration_start_ = 0;
  double process_cpu_at_iteration_start_ = 0;
  bool overlapped_ = false;
  bool update_in_flight_ = false;
  std::atomic<bool> update_done_signal_{false};
  // Where this iteration's time went, reset at every update: central
  // inference (backend Process calls: count, reports, wall seconds and each
  // call's latency) and the workers' own physics time as they report it.
  struct IterationTiming {
    int64_t inference_calls = 0;
    int64_t inference_reports = 0;
    double inference_seconds = 0;
    std::vector<double> inference_latency_s;
    double worker_physics_seconds = 0, worker_cpu_seconds = 0;
    int64_t episodes = 0, episodes_final_success = 0, episodes_any_success = 0;
  };
  // Per slot: has the running episode met the success criterion yet? Reset
  // when the slot is (re)assigned, since its environment restarts then.
  std::map<int, bool> episode_any_success_;
  IterationTiming timing_;
  EpisodeDiagnostics diagnostics_;
  bool stop_ = false;
  std::string stop_reason_;
};

}  // namespace e2eaff::server
