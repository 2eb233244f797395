#include "cli/map_picture.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "geometry/aabb.h"
#include "viz/camera.h"
#include "viz/colormap.h"
#include "viz/draw.h"
#include "viz/render.h"

namespace e2eaff::cli {

std::vector<MapView> DefaultMapViews() {
  // Seen from the front (+x) with z up, +y is the viewer's right.
  return {{"front-left", Eigen::Vector3d(1.0, -0.8, 0.5)},
          {"front", Eigen::Vector3d(1.0, 0.0, 0.25)},
          {"front-right", Eigen::Vector3d(1.0, 0.8, 0.5)},
          {"top", Eigen::Vector3d(0.25, 0.0, 1.0)}};
}

absl::StatusOr<viz::Image> RenderMapViews(const geometry::Points& points, const std::vector<float>& scores,
                                          const std::vector<uint8_t>& mask, const MapPictureOptions& o) {
  if (points.empty()) return absl::InvalidArgumentError("map picture: no points");
  if (scores.size() != points.size())
    return absl::InvalidArgumentError(absl::StrCat("map picture: ", scores.size(), " scores for ", points.size(), " points"));
  if (!mask.empty() && mask.size() != points.size())
    return absl::InvalidArgumentError(absl::StrCat("map picture: ", mask.size(), " mask values for ", points.size(), " points"));
  if (o.panel_px < 64 || o.panel_px > 4096) return absl::InvalidArgumentError("map picture: panel_px must be in [64, 4096]");
  if (o.views.empty()) return absl::InvalidArgumentError("map picture: no views");
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) return absl::InvalidArgumentError(absl::StrCat("map picture: point ", i, " is not finite"));
  }
  const geometry::Aabb box = geometry::ComputeAabb(points);
  const double diag = std::max(box.Diagonal(), 1e-9);
  const Eigen::Vector3d centre = box.Center();
  std::vector<viz::Rgb> colors(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const bool on = mask.empty() || mask[i] != 0;
    colors[i] = on ? viz::Turbo(scores[i]) : viz::Rgb{200, 200, 200};
  }
  const int n = static_cast<int>(o.views.size());
  viz::Image out(n * o.panel_px + kMapBarMargin, o.panel_px + kMapTitleMargin, viz::kWhite);
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector3d dir = o.views[v].view_dir.normalized();
    if (!dir.allFinite()) return absl::InvalidArgumentError(absl::StrCat("map picture: view ", v, " has no direction"));
    const Eigen::Vector3d eye = centre + dir * (1.6 * diag);
    const Eigen::Vector3d up = std::abs(dir.z()) > 0.999 ? Eigen::Vector3d(-1, 0, 0) : Eigen::Vector3d(0, 0, 1);
    auto cam = viz::PinholeCamera::LookAt(eye, centre, up, 0.7, o.panel_px, o.panel_px);
    if (!cam.ok()) return cam.status();
    cam->near_m = 1e-6 * diag;
    viz::Renderer r(*cam, viz::kWhite);
    if (o.mesh != nullptr) {
      viz::ShadingOptions shading;
      shading.ambient = 0.6;
      r.DrawMesh(*o.mesh, viz::Rgb{235, 235, 235}, shading);
      geometry::Points nudged = points;
      for (auto& p : nudged) p += ((eye - p.cast<double>()).normalized() * (0.005 * diag)).cast<float>();
      r.DrawPoints(nudged, colors, o.radius_px);
    } else {
      r.DrawPoints(points, colors, o.radius_px);
    }
    const viz::Image& img = r.image();
    const int x0 = v * o.panel_px, y0 = kMapTitleMargin;
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) out.Set(x0 + x, y0 + y, img.at(x, y));
    viz::DrawRect(&out, x0, y0, o.panel_px, o.panel_px, viz::Rgb{220, 220, 220});
    viz::DrawText(&out, x0 + 6, y0 + 6, o.views[v].caption, viz::kBlack, 1);
  }
  const int bar_x = n * o.panel_px + 16, bar_h = o.panel_px * 2 / 3;
  const int bar_y = kMapTitleMargin + (o.panel_px - bar_h) / 2;
  if (o.color_bar) {
    viz::DrawColorBar(&out, bar_x, bar_y, 14, bar_h, viz::ColorMap::kTurbo, "0", "1");
    viz::DrawText(&out, bar_x - 6, bar_y - 14, "SCORE", viz::kBlack, 1);
  }
  if (!o.title.empty()) viz::DrawText(&out, 8, 12, o.title, viz::kBlack, 2);
  return out;
}

}  // namespace e2eaff::cli
