// Multi-view pictures of an affordance map in the style of the paper's
// Fig. 4: the same scored cloud from several viewpoints side by side, target
// part points coloured by score (turbo, 0 blue .. 1 red), other points light
// grey, one shared colour scale with its labels, a title and one caption per
// view.
// Frame: the points' frame with z up and the object's front towards +x (the
// catalogue's object frame; query-affordance maps meshes into it first).
// Contract: RenderMapViews returns an image of (views * panel + bar margin) x
// (panel + title margin) pixels; errors (no points, size mismatch,
// non-finite points, bad panel size) are InvalidArgument.
// Thread-compatible.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "geometry/mesh.h"
#include "viz/image.h"

namespace e2eaff::cli {

struct MapView {
  std::string caption;
  Eigen::Vector3d view_dir;  // from the cloud's centre towards the camera
};

// front-left, front, front-right, top.
std::vector<MapView> DefaultMapViews();

struct MapPictureOptions {
  int panel_px = 360;
  int radius_px = 2;
  std::string title;
  bool color_bar = true;
  // Optional surface in the same frame, drawn light grey behind the points so
  // that the far side does not show through the gaps (points are nudged
  // towards the camera by 0.5 % of the box diagonal to win the depth test).
  const geometry::TriangleMesh* mesh = nullptr;
  std::vector<MapView> views = DefaultMapViews();
};

inline constexpr int kMapTitleMargin = 40;
inline constexpr int kMapBarMargin = 90;

absl::StatusOr<viz::Image> RenderMapViews(const geometry::Points& points, const std::vector<float>& scores,
                                          const std::vector<uint8_t>& mask, const MapPictureOptions& options);

}  // namespace e2eaff::cli
