// The seam between the rollout hub (which knows workers, slots and the wire
// format) and the learner (which knows observations, networks and PPO).
//
// Contract: called from the hub's single training thread only.
//  - Process() gets one batch of environment reports (already validated) and
//    returns one Decision per report, in order: an action (action_dim floats)
//    or "held" — the slot has closed its horizon of transitions for this
//    iteration and waits for Update().
//  - ReadyForUpdate() is true once every slot recording this iteration is held.
//  - Update() runs PPO (and the CP update), returns the iteration's metrics
//    and, for every held slot, its next action from the new policy.
//  - DropSlots() discards every transition of those slots in the current
//    iteration (a worker died or misbehaved), so no partial segment reaches
//    PPO; a dropped slot id may reappear later as a new slot.
//  - The overlapped schedule, for backends where SupportsOverlap(): once
//    ReadyForUpdate(), StartUpdate() returns the held slots' next actions from
//    the current policy and starts the update in the background; Process()
//    goes on with the current policy meanwhile and ReadyForUpdate() stays
//    false. The callback given to SetUpdateDoneCallback (called from another
//    thread, before the first StartUpdate) says the update has finished;
//    replacing it (with null at the end of a run) returns only once no call
//    of the old one is running;
//    FinishUpdate() then commits it and returns the iteration's metrics.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "e2eaff/v1/learner.pb.h"

namespace e2eaff::server {

struct SlotReport {
  int slot_id = 0;
  int object_index = 0;  // index into the run's object list
  const v1::EnvStep* step = nullptr;
};

struct Decision {
  bool acted = false;
  std::vector<float> action;
};

struct ReleasedAction {
  int slot_id = 0;
  std::vector<float> action;
};

class PolicyBackend {
 public:
  virtual ~PolicyBackend() = default;
  virtual int action_dim() const = 0;
  virtual absl::Status Process(const std::vector<SlotReport>& reports,
                               std::vector<Decision>* decisions) = 0;
  virtual bool ReadyForUpdate() const = 0;
  virtual absl::StatusOr<nlohmann::json> Update(std::vector<ReleasedAction>* released) = 0;
  virtual void DropSlots(const std::vector<int>& slot_ids) = 0;
  virtual int64_t policy_version() const = 0;
  // Whether the actions sent now are to be replaced by the workers' scripted
  // controllers (Actions.scripted: the scripted warm start); the backend
  // learns from the actions the workers report applying.
  virtual bool ScriptedActing() const { return false; }
  virtual float ScriptAppliedShare() const { return 1.f; }

  virtual bool SupportsOverlap() const { return false; }
  virtual void SetUpdateDoneCallback(std::function<void()> /*callback*/) {}
  virtual absl::Status StartUpdate(std::vector<ReleasedAction>* /*released*/) {
    return absl::UnimplementedError("this backend has no overlapped update");
  }
  virtual absl::StatusOr<nlohmann::json> FinishUpdate() {
    return absl::UnimplementedError("this backend has no overlapped update");
  }
};

}  // namespace e2eaff::server
