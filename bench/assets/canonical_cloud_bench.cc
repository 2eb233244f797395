// Benchmark: time to build one canonical cloud at the method's sizes
// (8192*32 samples per part -> FPS 65,536 -> HPR from 3 viewpoints -> FPS
// 8192), per stage, plus catalogue generation / loading times.
// Usage: canonical_cloud_bench [--objects N] [--threads T] [--out DIR]
// Prints measured figures; not a test.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <string>

#include <unistd.h>

#include "assets/canonical_cloud.h"
#include "assets/catalogue.h"
#include "geometry/fps.h"
#include "geometry/mesh.h"
#include "geometry/sampling.h"
#include "geometry/visibility.h"

using namespace e2eaff;
using Clock = std::chrono::steady_clock;

static double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

int main(int argc, char** argv) {
  int n_objects = 3;
  int threads = 1;
  std::string out = "/tmp/e2eaff_bench_assets_" + std::to_string(getpid());
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--objects")) n_objects = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--out")) out = argv[i + 1];
  }
  std::filesystem::remove_all(out);
  auto t0 = Clock::now();
  auto summary = assets::GenerateCatalogue(out, assets::kDefaultCatalogueSeed);
  if (!summary.ok()) {
    std::fprintf(stderr, "%s\n", std::string(summary.status().message()).c_str());
    return 1;
  }
  const double t_gen = Since(t0);
  t0 = Clock::now();
  auto cat = assets::LoadCatalogue(out);
  if (!cat.ok()) return 1;
  const double t_load = Since(t0);
  std::printf("catalogue: generate %zu task objects %.3f s, load %.3f s\n", summary->entries.size(), t_gen, t_load);

  assets::CanonicalCloudConfig cfg;  // method defaults
  cfg.num_threads = threads;
  std::printf("canonical cloud at method sizes: samples/part %lld, fps %lld, points %lld, FPS threads %d\n",
              static_cast<long long>(cfg.samples_per_part), static_cast<long long>(cfg.fps_points),
              static_cast<long long>(cfg.num_points), threads);
  // Pick objects spread over the catalogue (doors and drawers).
  const size_t step = cat->objects.size() / std::max(1, n_objects);
  double total = 0, total_cpu = 0;
  for (int k = 0; k < n_objects; ++k) {
    const assets::TaskObject& t = cat->objects[(k * step) % cat->objects.size()].object;
    t0 = Clock::now();
    const std::clock_t c0 = std::clock();
    auto cloud = assets::BuildCanonicalCloud(t, cfg);
    const double secs = Since(t0);
    const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    if (!cloud.ok()) {
      std::fprintf(stderr, "%s\n", std::string(cloud.status().message()).c_str());
      return 1;
    }
    int on = 0;
    for (uint8_t m : cloud->on_target) on += m;
    std::printf("  %-22s build %.2f s wall, %.2f s CPU (%zu points, %d on target)\n", t.id.c_str(), secs, cpu,
                cloud->points.size(), on);
    total += secs;
    total_cpu += cpu;
  }
  std::printf("mean build time: %.2f s wall, %.2f s CPU per object\n", total / n_objects, total_cpu / n_objects);

  // Stage breakdown on the first object (same pipeline, timed per stage).
  const assets::TaskObject& t = cat->objects[0].object;
  geometry::TriangleMesh body, target;
  for (const auto& m : t.body.meshes) geometry::AppendMesh(geometry::TriangleMesh{m.vertices, m.triangles}, &body);
  for (const auto& m : t.target.meshes) {
    geometry::AppendMesh(geometry::TransformMesh(geometry::TriangleMesh{m.vertices, m.triangles}, t.PartInObject(0)),
                         &target);
  }
  t0 = Clock::now();
  auto s0 = geometry::SampleSurface(body, cfg.samples_per_part, 1);
  auto s1 = geometry::SampleSurface(target, cfg.samples_per_part, 2);
  const double t_sample = Since(t0);
  geometry::Points pts = s0->points;
  pts.insert(pts.end(), s1->points.begin(), s1->points.end());
  geometry::FpsOptions fo;
  fo.num_threads = threads;
  t0 = Clock::now();
  auto idx = geometry::FarthestPointSample(pts, cfg.fps_points, fo);
  const double t_fps1 = Since(t0);
  geometry::Points p1 = geometry::Gather(pts, *idx);
  t0 = Clock::now();
  auto vis = geometry::VisiblePointIndicesUnion(p1, assets::CanonicalViewpoints(t, cfg));
  const double t_hpr = Since(t0);
  geometry::Points p2 = geometry::Gather(p1, *vis);
  t0 = Clock::now();
  auto idx2 = geometry::FarthestPointSample(p2, cfg.num_points, fo);
  const double t_fps2 = Since(t0);
  std::printf("stages (%s): sample 2x%lld %.3f s | FPS %zu->%lld %.3f s | HPR x3 (%zu visible) %.3f s | FPS %zu->%lld %.3f s\n",
              t.id.c_str(), static_cast<long long>(cfg.samples_per_part), t_sample, pts.size(),
              static_cast<long long>(cfg.fps_points), t_fps1, vis->size(), t_hpr, p2.size(),
              static_cast<long long>(cfg.num_points), t_fps2);
  std::filesystem::remove_all(out);
  return idx2.ok() ? 0 : 1;
}
