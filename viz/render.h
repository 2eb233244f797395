// A small z-buffered CPU renderer: point splats and flat-shaded triangles.
//
// Contract: a Renderer owns an RGB image and a float depth buffer (camera z,
// metres; +inf = empty) for one PinholeCamera. Draw calls composite with a
// depth test (nearer wins; equal depth keeps the earlier fragment), so the
// result does not depend on draw order except for exact ties. Points are
// square splats of side 2*radius_px+1 centred on the projected pixel, at the
// point's depth. Triangles are rasterised at pixel centres (top-left fill
// rule not guaranteed; shared edges may be drawn twice), with per-pixel
// perspective-correct depth, flat Lambert shading from a headlight-style
// directional light plus ambient. Triangles crossing the near plane are
// skipped (meshes are expected in front of the camera).
// Single-threaded; cost O(pixels covered).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/labeled_cloud.h"
#include "geometry/mesh.h"
#include "viz/camera.h"
#include "viz/image.h"

namespace e2eaff::viz {

struct ShadingOptions {
  // Light direction in the camera frame (towards the light); default from the
  // camera, slightly above-left.
  Eigen::Vector3d light_dir_camera = Eigen::Vector3d(-0.3, -0.5, -1.0);
  double ambient = 0.35;
  bool two_sided = true;  // shade back faces like front faces.
};

class Renderer {
 public:
  Renderer(const PinholeCamera& camera, Rgb background = kWhite);

  void Clear();
  // colors: empty (use `color` for all), or one per point.
  void DrawPoints(const geometry::Points& points_in_world, const std::vector<Rgb>& colors,
                  int radius_px = 1, Rgb color = kBlack);
  void DrawMesh(const geometry::TriangleMesh& mesh_in_world, Rgb color,
                const ShadingOptions& shading = {});
  void DrawTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    Rgb color, const ShadingOptions& shading = {});
  // A 3-D segment drawn as a depth-tested line of `thickness_px`.
  void DrawSegment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, Rgb color,
                   int thickness_px = 1);

  const Image& image() const { return image_; }
  Image& mutable_image() { return image_; }
  const std::vector<float>& depth() const { return depth_; }
  const PinholeCamera& camera() const { return camera_; }

 private:
  bool DepthTest(int x, int y, float z);
  PinholeCamera camera_;
  Rgb background_;
  Image image_;
  std::vector<float> depth_;
};

}  // namespace e2eaff::viz
