// Per-iteration diagnostics of the training episodes, to see where an
// opening task fails: did the hand reach the handle, grasp it, move the part,
// succeed? Fed with every outcome report (v1::EnvStep fields 11–14, filled by
// the worker, sim_worker/sim_env_runner.h) and written into the iteration's
// metrics row (docs/TRAINING.md, "metrics.jsonl").
//
// Contract:
//  - Episode flags are "at some step of the episode" (the steps the server
//    saw, i.e. the outcomes of actions it sent): near_handle, grasped,
//    part_displacement > kMovedThreshold, success; plus success at the final
//    step. An episode is counted in the iteration whose reports contain its
//    done step; episodes that are still running carry over.
//  - Reward terms are means per reported step over every outcome of the
//    iteration (ended episodes or not) that carried terms; non-finite values
//    are skipped.
//  - Breakdowns: by handle kind (assets::HandleKindOf: bar, knob, none,
//    other) with the shares and the term means; by object id with the shares
//    only. Objects are identified by their index in the run's object list;
//    an index out of range counts under handle kind "unknown" / id "#index".
//  - Episodes that began from a demonstration state (EnvStep field 15,
//    env.reset.demo_start_share) are kept out of every count above and
//    counted apart: demo_episodes, demo_episode_success_any / _final and
//    demo_episode_grasp (their steps still count in the term means).
//  - ResetSlot forgets a slot's running episode (its environment restarted).
// Thread-compatible: the hub calls it under its mutex.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "e2eaff/v1/learner.pb.h"

namespace e2eaff::server {

struct DiagnosticsObject {
  std::string id;
  std::string handle_kind;
};

class EpisodeDiagnostics {
 public:
  // |q − q at reset| above which the part counts as moved, rad or m.
  static constexpr double kMovedThreshold = 0.01;
  static constexpr int kTerms = 14;
  // The names of v1::RewardTerms / sim::RewardTerms, in field order.
  static const char* const kTermNames[kTerms];

  explicit EpisodeDiagnostics(std::vector<DiagnosticsObject> objects = {});

  // One report with an outcome (has_outcome) of slot `slot_id`, which
  // simulates object `object_index`.
  void Add(int slot_id, int object_index, const v1::EnvStep& e);
  void ResetSlot(int slot_id);
  // Adds this iteration's fields to `row` (episode_near_handle,
  // episode_grasp, episode_moved when episodes ended; reward_terms_mean when
  // steps carried terms; diagnostics_by_handle, diagnostics_by_object) and
  // starts the next iteration's counts.
  void WriteAndReset(nlohmann::json* row);

 private:
  struct Running {
    bool near = false, grasp = false, moved = false, success = false;
  };
  struct Counts {
    int64_t episodes = 0, near = 0, grasp = 0, moved = 0, success_any = 0, success_final = 0;
    void Add(const Running& r, bool final_success);
    nlohmann::json Shares() const;
  };
  struct Terms {
    int64_t steps = 0;
    double sum[kTerms] = {};
    void Add(const double* v);
    nlohmann::json Means() const;
  };
  const std::string& KindOf(int object_index) const;
  std::string IdOf(int object_index) const;

  std::vector<DiagnosticsObject> objects_;
  std::map<int, Running> running_;  // by slot
  Counts all_;
  Counts demo_;  // episodes that began from a demonstration state
  Terms terms_;
  std::map<std::string, Counts> by_handle_;
  std::map<std::string, Terms> terms_by_handle_;
  std::map<std::string, Counts> by_object_;
};

}  // namespace e2eaff::server
