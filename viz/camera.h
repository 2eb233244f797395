// A pinhole camera.
//
// Camera frame (OpenCV convention): x right, y down, z forward (the viewing
// direction). camera_in_world maps camera coordinates to world. Pixel (u, v)
// has u to the right and v down, the centre of pixel (0,0) at (0.5, 0.5);
// the principal point is the image centre; square pixels with
// focal_px = 0.5 * height / tan(fov_y / 2). Units: metres, radians, pixels.
// Thread-compatible value type.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"

namespace e2eaff::viz {

struct PinholeCamera {
  int width = 640;
  int height = 480;
  double fov_y_rad = 0.8;
  Eigen::Isometry3d camera_in_world = Eigen::Isometry3d::Identity();
  double near_m = 1e-3;

  // Camera at `eye` looking at `target`; `up` is the world direction that
  // appears up in the image. Errors: eye == target, up parallel to the view
  // direction, fov not in (0, pi), non-positive size.
  static absl::StatusOr<PinholeCamera> LookAt(const Eigen::Vector3d& eye,
                                              const Eigen::Vector3d& target,
                                              const Eigen::Vector3d& up, double fov_y_rad,
                                              int width, int height);

  double focal_px() const;
  // Projects a world point; false if it is behind the near plane. `depth` is
  // the camera-frame z (metres).
  bool Project(const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel, double* depth) const;
};

}  // namespace e2eaff::viz
