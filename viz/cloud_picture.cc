#include "viz/cloud_picture.h"

#include "absl/strings/str_cat.h"
#include "geometry/aabb.h"
#include "viz/camera.h"
#include "viz/draw.h"
#include "viz/render.h"

namespace e2eaff::viz {

absl::StatusOr<Image> RenderScoredCloud(const geometry::Points& points, const std::vector<float>& scores,
                                        const CloudPictureOptions& o) {
  if (points.empty()) return absl::InvalidArgumentError("cloud picture: no points");
  if (scores.size() != points.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cloud picture: ", scores.size(), " scores for ", points.size(), " points"));
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("cloud picture: point ", i, " is not finite"));
    }
  }
  const geometry::Aabb box = geometry::ComputeAabb(points);
  const double diag = std::max(box.Diagonal(), 1e-6);
  if (!(o.view_dir.norm() > 0)) return absl::InvalidArgumentError("cloud picture: view_dir is zero");
  const Eigen::Vector3d centre = box.Center();
  const Eigen::Vector3d eye = centre + o.view_dir.normalized() * (o.distance_factor * diag);
  // z up unless looking straight along z.
  const Eigen::Vector3d up =
      std::abs(o.view_dir.normalized().z()) > 0.999 ? Eigen::Vector3d(1, 0, 0) : Eigen::Vector3d(0, 0, 1);
  absl::StatusOr<PinholeCamera> cam = PinholeCamera::LookAt(eye, centre, up, o.fov_y_rad, o.width, o.height);
  if (!cam.ok()) return cam.status();
  Renderer r(*cam, o.background);
  std::vector<Rgb> colors(points.size());
  for (size_t i = 0; i < points.size(); ++i) colors[i] = MapColor(o.map, scores[i]);
  r.DrawPoints(points, colors, o.radius_px);
  Image img = r.image();
  if (o.color_bar) {
    const int h = std::max(20, o.height / 3);
    DrawColorBar(&img, o.width - 40, 20, 12, h, o.map, o.low_label, o.high_label);
  }
  if (!o.title.empty()) DrawText(&img, 8, 8, o.title, kBlack, 2);
  return img;
}

}  // namespace e2eaff::viz
