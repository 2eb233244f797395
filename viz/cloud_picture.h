// One-call pictures of a point cloud coloured by a per-point score in [0, 1]
// (affordance maps, masks): the camera is fitted to the cloud's bounding box,
// points are splatted with a z-buffer, and a colour-scale bar and a title are
// drawn. World frame = the points' frame, z up (the object frame: front +x).
// Errors: InvalidArgument for no points, scores.size() != points.size(),
// non-finite points, or a bad camera (see PinholeCamera::LookAt).
// Thread-compatible.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "viz/colormap.h"
#include "viz/image.h"

namespace e2eaff::viz {

struct CloudPictureOptions {
  int width = 640;
  int height = 480;
  double fov_y_rad = 0.7;
  // Direction from the box centre towards the camera (need not be unit).
  Eigen::Vector3d view_dir = Eigen::Vector3d(1.0, 0.6, 0.5);
  double distance_factor = 1.5;  // camera distance = factor * box diagonal
  int radius_px = 2;
  ColorMap map = ColorMap::kTurbo;
  std::string title;
  bool color_bar = true;
  std::string low_label = "0", high_label = "1";
  Rgb background = kWhite;
};

absl::StatusOr<Image> RenderScoredCloud(const geometry::Points& points, const std::vector<float>& scores,
                                        const CloudPictureOptions& options = {});

}  // namespace e2eaff::viz
