// Recording one episode (poses per step) and writing / reading it as JSON,
// for the e2eaff-sim tool and for rendering.
//
// Contract: RunEpisode resets the env (with `seed`), runs the controller for
// the task's episode length (or until done) and returns the record: step 0 is
// the reset observation, steps 1… the results. The JSON holds the geometry
// needed to draw the scene (object boxes, robot capsules) and per step the
// poses of the object, target part, hand, tip, fingers and every robot link,
// q, reward terms, success, contacts. Errors as Status (I/O names the path).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "sim_worker/controllers.h"
#include "sim_worker/env.h"

namespace e2eaff::sim {

struct EpisodeStep {
  StepResult result;             // for step 0: only result.obs is meaningful
  std::vector<Pose> link_poses;  // RobotModel::links order
};

struct EpisodeRecord {
  std::string task;
  std::string object_id;
  uint64_t seed = 0;
  nlohmann::json geometry;  // boxes and capsules, see episode.cc
  std::vector<EpisodeStep> steps;
  bool success_any = false;
  double max_penetration_m = 0.0;
};

absl::StatusOr<EpisodeRecord> RunEpisode(Env& env, Controller& controller, uint64_t seed);
// The record of an episode driven from outside (the worker's recording of
// server-driven episodes): Begin at a reset, Add each step's result (with
// its link_poses), Finish when done.
class EpisodeRecorder {
 public:
  void Begin(const Env& env, uint64_t seed);
  void Add(StepResult result);
  bool active() const { return active_; }
  EpisodeRecord Finish();

 private:
  EpisodeRecord rec_;
  bool active_ = false;
};
nlohmann::json EpisodeToJson(const EpisodeRecord& record);
absl::Status WriteEpisode(const EpisodeRecord& record, const std::string& path);
absl::StatusOr<nlohmann::json> ReadEpisodeJson(const std::string& path);

}  // namespace e2eaff::sim
