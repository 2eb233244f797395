#include "viz/camera.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace e2eaff::viz {

absl::StatusOr<PinholeCamera> PinholeCamera::LookAt(const Eigen::Vector3d& eye,
                                                    const Eigen::Vector3d& target,
                                                    const Eigen::Vector3d& up, double fov_y_rad,
                                                    int width, int height) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("camera size ", width, "x", height, " must be positive"));
  }
  if (!(fov_y_rad > 0 && fov_y_rad < M_PI)) {
    return absl::InvalidArgumentError(absl::StrCat("camera fov_y_rad ", fov_y_rad, " not in (0, pi)"));
  }
  if (!eye.allFinite() || !target.allFinite() || !up.allFinite()) {
    return absl::InvalidArgumentError("camera eye/target/up not finite");
  }
  const Eigen::Vector3d f = target - eye;
  if (f.norm() < 1e-12) return absl::InvalidArgumentError("camera eye equals target");
  const Eigen::Vector3d z = f.normalized();
  const Eigen::Vector3d xr = z.cross(up);  // right = forward x up
  if (xr.norm() < 1e-9 * std::max(1.0, up.norm())) {
    return absl::InvalidArgumentError("camera up is parallel to the viewing direction");
  }
  const Eigen::Vector3d x = xr.normalized();
  const Eigen::Vector3d y = z.cross(x);  // down
  PinholeCamera cam;
  cam.width = width;
  cam.height = height;
  cam.fov_y_rad = fov_y_rad;
  cam.camera_in_world.setIdentity();
  cam.camera_in_world.linear().col(0) = x;
  cam.camera_in_world.linear().col(1) = y;
  cam.camera_in_world.linear().col(2) = z;
  cam.camera_in_world.translation() = eye;
  return cam;
}

double PinholeCamera::focal_px() const { return 0.5 * height / std::tan(0.5 * fov_y_rad); }

bool PinholeCamera::Project(const Eigen::Vector3d& p, Eigen::Vector2d* pixel, double* depth) const {
  const Eigen::Vector3d c = camera_in_world.inverse() * p;
  if (c.z() < near_m) return false;
  const double f = focal_px();
  *pixel = Eigen::Vector2d(0.5 * width + f * c.x() / c.z(), 0.5 * height + f * c.y() / c.z());
  *depth = c.z();
  return true;
}

}  // namespace e2eaff::viz
