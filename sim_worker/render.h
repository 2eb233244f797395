// Rendering a recorded episode (episode.h JSON) to PNG frames from a fixed
// camera, on the CPU, with viz/ (geometry engineer's rasteriser and PNG
// writer). Boxes of the object and capsules of the robot are drawn as
// triangle meshes, the camera looks at the object's front from the
// robot's side and slightly above.
//
// Contract: returns the number of frames written (frame_00000.png, …) or a
// Status naming the file / field at fault. Thread-compatible.
#pragma once

#include <string>

#include "absl/status/statusor.h"

namespace e2eaff::sim {

struct RenderOptions {
  int width = 480;
  int height = 360;
  int every = 4;  // render every n-th recorded step (the last one always)
};

absl::StatusOr<int> RenderEpisodeFile(const std::string& episode_json,
                                      const std::string& out_dir,
                                      const RenderOptions& options = {});

}  // namespace e2eaff::sim
