// Rollout storage: one environment slot's record of the iteration being
// collected, and the gather that turns the recording slots into one PPO batch
// (torch-free).
//
// A slot's segment holds `count` closed transitions t = 0..count-1 and, while
// it collects, one opened transition whose outcome has not arrived yet:
//   observation rows  cloud/state   count (+1: the pending or s_H row)
//   opened rows       action/mean/log_std/logp/value/version   count (+1 pending)
//   closed rows       reward/done/scripted/labelled   count (label: count × A)
// `version` is the policy version (Trainer::policy_version()) that sampled
// each opened action: with the overlapped schedule a segment may mix two
// versions, and PPO's ratio (and its KL) is taken against the policy that
// acted (its `logp`, `mean` and `log_std`, stored), never recomputed.
// A slot is `waiting` once it holds `horizon` closed transitions plus s_H.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

namespace e2eaff::learner {

struct SlotRecord {
  int32_t object = -1;
  bool recording = false;  // contributes to the iteration being collected
  bool waiting = false;    // holds `horizon` transitions + s_H
  // Dropped (DropSlots) and not heard from since: it does not join the next
  // iteration's recording until it reports again (its environment may be
  // gone for good, e.g. its worker died and no other took the slot).
  bool dormant = false;
  float success_ema = 0.f;
  bool episode_succeeded = false;  // some step of the running episode succeeded
  int count = 0;           // closed transitions
  std::vector<float> cloud, state;
  std::vector<float> action, mean, log_std, logp, value;
  std::vector<int64_t> version;
  std::vector<float> reward, done;
  std::vector<float> scripted;  // closed rows: 1 = the action was the worker's script (BC sample)
  // Closed rows: 1 = the policy acted and the worker's script labelled the
  // state (label: its action, A per row; zeros when unlabelled): PPO plus
  // the auxiliary behaviour-cloning term (VariantConfig::bc_aux_coef).
  std::vector<float> labelled, label;

  int OpenRows(int action_dim) const { return static_cast<int>(action.size() / action_dim); }
  bool PendingOpen(int action_dim) const { return OpenRows(action_dim) > count; }
  void ClearSegment();
  // Keeps only the last observation row (s_H of a finished segment) as the
  // next segment's row 0.
  void KeepLastObservation(int64_t cloud_row, int state_dim);
};

// The recording slots' segments in slot-id order, flattened env-major
// ([E][H] rows), with s_H of each slot apart.
struct GatheredRollout {
  std::vector<int32_t> slot_ids;  // E
  int64_t envs = 0, horizon = 0;
  std::vector<float> cloud, state, action, mean, log_std, logp, value, reward, done, scripted, labelled;
  std::vector<float> label;       // [E*H][A]
  std::vector<int64_t> version;   // [E*H]
  std::vector<float> next_cloud, next_state;  // [E] rows of s_H
};

// Requires every recording slot to be waiting (horizon transitions + s_H).
GatheredRollout GatherRollout(const std::map<int32_t, SlotRecord>& slots, int horizon, int64_t cloud_row,
                              int state_dim, int action_dim);

}  // namespace e2eaff::learner
