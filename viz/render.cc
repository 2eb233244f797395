#include "viz/render.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace e2eaff::viz {
namespace {

constexpr float kEmpty = std::numeric_limits<float>::infinity();

Rgb Shade(Rgb c, double intensity) {
  auto s = [&](uint8_t v) {
    return static_cast<uint8_t>(std::clamp(std::lround(v * intensity), 0L, 255L));
  };
  return {s(c.r), s(c.g), s(c.b)};
}

}  // namespace

Renderer::Renderer(const PinholeCamera& camera, Rgb background)
    : camera_(camera), background_(background), image_(camera.width, camera.height, background),
      depth_(static_cast<size_t>(std::max(0, camera.width)) * std::max(0, camera.height), kEmpty) {}

void Renderer::Clear() {
  image_.Fill(background_);
  std::fill(depth_.begin(), depth_.end(), kEmpty);
}

bool Renderer::DepthTest(int x, int y, float z) {
  if (!image_.InBounds(x, y)) return false;
  float& d = depth_[static_cast<size_t>(y) * camera_.width + x];
  if (!(z < d)) return false;
  d = z;
  return true;
}

void Renderer::DrawPoints(const geometry::Points& points, const std::vector<Rgb>& colors, int radius_px,
                          Rgb color) {
  const Eigen::Isometry3d w2c_d = camera_.camera_in_world.inverse();
  const Eigen::Matrix3f r = w2c_d.linear().cast<float>();
  const Eigen::Vector3f t = w2c_d.translation().cast<float>();
  const float f = static_cast<float>(camera_.focal_px());
  const float cx = 0.5f * camera_.width, cy = 0.5f * camera_.height;
  const float near = static_cast<float>(camera_.near_m);
  radius_px = std::max(0, radius_px);
  const bool per_point = colors.size() == points.size();
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f c = r * points[i] + t;
    if (!(c.z() >= near)) continue;
    const int u = static_cast<int>(std::floor(cx + f * c.x() / c.z()));
    const int v = static_cast<int>(std::floor(cy + f * c.y() / c.z()));
    if (u + radius_px < 0 || v + radius_px < 0 || u - radius_px >= camera_.width ||
        v - radius_px >= camera_.height) {
      continue;
    }
    const Rgb col = per_point ? colors[i] : color;
    for (int y = v - radius_px; y <= v + radius_px; ++y) {
      for (int x = u - radius_px; x <= u + radius_px; ++x) {
        if (DepthTest(x, y, c.z())) image_.Set(x, y, col);
      }
    }
  }
}

void Renderer::DrawTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                            Rgb color, const ShadingOptions& shading) {
  const Eigen::Isometry3d w2c = camera_.camera_in_world.inverse();
  const Eigen::Vector3d p[3] = {w2c * a, w2c * b, w2c * c};
  for (const auto& q : p) {
    if (!(q.z() >= camera_.near_m)) return;
  }
  Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
  if (n.norm() <= 0) return;
  n.normalize();
  if (n.dot(p[0]) > 0) {  // facing away from the camera
    if (!shading.two_sided) return;
    n = -n;
  }
  const double lambert = std::max(0.0, n.dot(shading.light_dir_camera.normalized()));
  const Rgb shaded = Shade(color, shading.ambient + (1.0 - shading.ambient) * lambert);
  const double f = camera_.focal_px();
  double sx[3], sy[3], iz[3];
  for (int i = 0; i < 3; ++i) {
    sx[i] = 0.5 * camera_.width + f * p[i].x() / p[i].z();
    sy[i] = 0.5 * camera_.height + f * p[i].y() / p[i].z();
    iz[i] = 1.0 / p[i].z();
  }
  const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
  if (std::abs(area) < 1e-12) return;
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min({sx[0], sx[1], sx[2]}))));
  const int x1 = std::min(camera_.width - 1, static_cast<int>(std::ceil(std::max({sx[0], sx[1], sx[2]}))));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min({sy[0], sy[1], sy[2]}))));
  const int y1 = std::min(camera_.height - 1, static_cast<int>(std::ceil(std::max({sy[0], sy[1], sy[2]}))));
  const double inv_area = 1.0 / area;
  for (int y = y0; y <= y1; ++y) {
    const double py = y + 0.5;
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5;
      const double w0 = ((sx[1] - px) * (sy[2] - py) - (sx[2] - px) * (sy[1] - py)) * inv_area;
      const double w1 = ((sx[2] - px) * (sy[0] - py) - (sx[0] - px) * (sy[2] - py)) * inv_area;
      const double w2 = 1.0 - w0 - w1;
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      const double z = 1.0 / (w0 * iz[0] + w1 * iz[1] + w2 * iz[2]);
      if (DepthTest(x, y, static_cast<float>(z))) image_.Set(x, y, shaded);
    }
  }
}

void Renderer::DrawMesh(const geometry::TriangleMesh& mesh, Rgb color, const ShadingOptions& shading) {
  const int n = static_cast<int>(mesh.vertices.size());
  for (const auto& t : mesh.triangles) {
    if (t.minCoeff() < 0 || t.maxCoeff() >= n) continue;
    DrawTriangle(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], color, shading);
  }
}

void Renderer::DrawSegment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, Rgb color, int thickness_px) {
  Eigen::Vector2d pa, pb;
  double za, zb;
  if (!camera_.Project(a, &pa, &za) || !camera_.Project(b, &pb, &zb)) return;
  const double len = (pb - pa).norm();
  if (!std::isfinite(len) || len > 1e5) return;
  const int steps = std::max(1, static_cast<int>(std::ceil(len)));
  const int h = std::max(0, thickness_px - 1) / 2;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const Eigen::Vector2d q = pa + t * (pb - pa);
    const float z = static_cast<float>(1.0 / ((1 - t) / za + t / zb));
    const int u = static_cast<int>(std::floor(q.x())), v = static_cast<int>(std::floor(q.y()));
    for (int y = v - h; y <= v + h; ++y) {
      for (int x = u - h; x <= u + h; ++x) {
        if (DepthTest(x, y, z)) image_.Set(x, y, color);
      }
    }
  }
}

}  // namespace e2eaff::viz
