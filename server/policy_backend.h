// The seam between the rollout hub (which knows workers, slots and the wire
// format) and the learner (which knows observations, networks and PPO).
//
// Contract: called from the hub's single training thread only. Process() is
// given one batch of environment reports; for each report with
// `opens_transition` it returns one action (action_dim floats) in the same
// order. A report with `closes_transition` carries the reward/done/timeout of
// the transition the slot opened last. `DropSlot` discards every transition of
// the slot in the current iteration (a worker died or misbehaved), so no
// partial segment reaches PPO. Update() runs once every active slot has closed
// `horizon` transitions.
#pragma once

#include <cstdint>
#include <string>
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
  bool closes_transition = false;
  bool opens_transition = false;
};

class PolicyBackend {
 public:
  virtual ~PolicyBackend() = default;
  virtual int action_dim() const = 0;
  virtual absl::Status Process(const std::vector<SlotReport>& reports,
                               std::vector<std::vector<float>>* actions) = 0;
  // PPO (and CP) update; returns the iteration's metrics.
  virtual absl::StatusOr<nlohmann::json> Update() = 0;
  virtual void DropSlot(int slot_id) = 0;
  virtual int64_t policy_version() const = 0;
};

}  // namespace e2eaff::server
