#include "sim_worker/render.h"

#include "absl/status/status.h"

namespace e2eaff::sim {

// viz/ (PNG writer, camera, rasteriser) is not merged yet; see the report.
absl::StatusOr<int> RenderEpisodeFile(const std::string&, const std::string&,
                                      const RenderOptions&) {
  return absl::UnimplementedError("render: viz/ (e2eaff_viz) is not available in this build yet");
}

}  // namespace e2eaff::sim
