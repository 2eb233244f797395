// Timings of the CPU renderer and PNG encoder (prints figures; not a test).
// Usage: viz_bench [OUT_DIR]  (writes sample images there when given)
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <functional>
#include <string>
#include <vector>

#include "geometry/fps.h"
#include "geometry/mesh.h"
#include "geometry/sampling.h"
#include "viz/camera.h"
#include "viz/colormap.h"
#include "viz/draw.h"
#include "viz/plot.h"
#include "viz/png.h"
#include "viz/render.h"

using namespace e2eaff;

namespace {
double CpuMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
double MedianMs(int reps, const std::function<void()>& f) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const double t0 = CpuMs();
    f();
    t.push_back(CpuMs() - t0);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  const std::string out_dir = argc > 1 ? argv[1] : "";
  geometry::TriangleMesh cabinet = geometry::MakeBoxMesh({0.35, 0.4, 0.6});
  geometry::AppendMesh(geometry::MakeBoxMesh({0.01, 0.38, 0.58}, Eigen::Isometry3d(Eigen::Translation3d(0.37, 0, 0))), &cabinet);
  geometry::AppendMesh(geometry::MakeBoxMesh({0.03, 0.01, 0.08}, Eigen::Isometry3d(Eigen::Translation3d(0.41, 0.3, 0))), &cabinet);
  auto cam = viz::PinholeCamera::LookAt({2.0, 1.0, 1.0}, {0, 0, 0}, {0, 0, 1}, 0.7, 640, 480);
  if (!cam.ok()) return 1;
  for (int n : {2048, 8192}) {
    const geometry::Points pts = geometry::SampleSurface(cabinet, n, 5)->points;
    std::vector<viz::Rgb> colors(n);
    for (int i = 0; i < n; ++i) colors[i] = viz::Turbo(0.5 + 0.5 * pts[i].z() / 0.6);
    for (int r : {1, 2}) {
      viz::Renderer ren(*cam);
      const double t = MedianMs(21, [&] {
        ren.Clear();
        ren.DrawPoints(pts, colors, r);
      });
      std::printf("points %d at 640x480, splat radius %d px: %.2f ms (incl. clear)\n", n, r, t);
      if (!out_dir.empty() && n == 8192 && r == 2) {
        viz::DrawColorBar(&ren.mutable_image(), 600, 20, 12, 200, viz::ColorMap::kTurbo, "0", "1");
        viz::DrawText(&ren.mutable_image(), 10, 10, "AFFORDANCE 8192 PTS", viz::kBlack, 2);
        (void)viz::WritePng(out_dir + "/points.png", ren.image());
      }
    }
  }
  {
    viz::Renderer ren(*cam);
    const double t = MedianMs(21, [&] {
      ren.Clear();
      ren.DrawMesh(cabinet, {180, 140, 100});
    });
    std::printf("mesh (%zu triangles, 3 boxes) at 640x480: %.2f ms (incl. clear)\n", cabinet.triangles.size(), t);
    std::string png;
    const double tp = MedianMs(11, [&] { png = *viz::EncodePng(ren.image()); });
    std::printf("png encode 640x480 rgb: %.2f ms, %zu bytes\n", tp, png.size());
    if (!out_dir.empty()) (void)viz::WritePng(out_dir + "/mesh.png", ren.image());
  }
  {
    viz::LineSeries a{"success rate", {}, {}, std::nullopt}, b{"value loss", {}, {}, std::nullopt};
    for (int i = 0; i <= 200; ++i) {
      a.x.push_back(i * 5632);
      a.y.push_back(1 - std::exp(-i / 60.0));
      b.x.push_back(i * 5632);
      b.y.push_back(0.8 * std::exp(-i / 30.0) + 0.05);
    }
    viz::LinePlotOptions o;
    o.title = "Train: open door";
    o.x_label = "samples";
    o.y_label = "rate / loss";
    viz::Image img;
    const double t = MedianMs(11, [&] { img = *viz::RenderLinePlot({a, b}, o); });
    std::printf("line plot 800x500, 2 series x 201 points: %.2f ms\n", t);
    if (!out_dir.empty()) (void)viz::WritePng(out_dir + "/plot.png", img);
  }
  return 0;
}
