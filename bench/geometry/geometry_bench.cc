// Timings of the geometry primitives on the sizes the method uses (prints
// figures; not a test). Usage: geometry_bench [--quick] [--naive]
//   --naive also times the O(N*k) reference FPS on 262144 -> 65536 (slow).
#include <algorithm>
#include <ctime>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "geometry/fps.h"
#include "geometry/mesh.h"
#include "geometry/radius_count.h"
#include "geometry/sampling.h"
#include "geometry/transform.h"
#include "geometry/visibility.h"

using namespace e2eaff::geometry;

namespace {

// CPU time of this (single-threaded) process in ms: the build machine is
// shared, so wall time would mostly measure the other jobs.
double NowMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Median CPU time (ms) of `reps` runs.
double MedianMs(int reps, const std::function<void()>& f) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const double t0 = NowMs();
    f();
    t.push_back(NowMs() - t0);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// A cabinet-like object: a body of five panels (open front) and a door.
TriangleMesh Body() {
  TriangleMesh m;
  const double w = 0.4, h = 0.6, d = 0.35, t = 0.01;
  auto add = [&](Eigen::Vector3d he, Eigen::Vector3d c) {
    AppendMesh(MakeBoxMesh(he, Eigen::Isometry3d(Eigen::Translation3d(c))), &m);
  };
  add({d, w, t}, {0, 0, -h});
  add({d, w, t}, {0, 0, h});
  add({d, t, h}, {0, -w, 0});
  add({d, t, h}, {0, w, 0});
  add({t, w, h}, {-d, 0, 0});
  return m;
}
TriangleMesh Door() {
  TriangleMesh m = MakeBoxMesh({0.01, 0.4, 0.6}, Eigen::Isometry3d(Eigen::Translation3d(0.36, 0, 0)));
  AppendMesh(MakeBoxMesh({0.02, 0.01, 0.08}, Eigen::Isometry3d(Eigen::Translation3d(0.39, 0.3, 0))), &m);
  return m;
}

template <typename T>
T Ok(absl::StatusOr<T> s) {
  if (!s.ok()) {
    std::fprintf(stderr, "error: %s\n", std::string(s.status().message()).c_str());
    std::exit(1);
  }
  return *std::move(s);
}

}  // namespace

int main(int argc, char** argv) {
  bool naive = false, quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--naive")) naive = true;
    if (!std::strcmp(argv[i], "--quick")) quick = true;
  }
  const int reps = quick ? 3 : 7;

  // 1) Radius counts: 2048 cloud points against 512 contacts.
  {
    std::mt19937_64 rng(1);
    const TriangleMesh door = Door();
    const Points cloud = Ok(SampleSurface(door, 2048, 2)).points;
    const Points contacts = Ok(SampleSurface(door, 512, 3)).points;
    for (float radius : {0.02f, 0.05f, 0.1f}) {
      std::vector<int32_t> a, b;
      const double tg = MedianMs(reps * 3, [&] { a = Ok(RadiusCounts(cloud, contacts, radius)); });
      const double tb = MedianMs(reps * 3, [&] { b = Ok(RadiusCountsBruteForce(cloud, contacts, radius)); });
      std::printf("radius_counts 2048x512 r=%.2f m: grid %.3f ms, brute force %.3f ms, brute/grid %.2fx, equal=%d\n",
                  radius, tg, tb, tb / tg, a == b);
    }
  }

  // 2) FPS.
  const TriangleMesh body = Body(), door = Door();
  Points big = Ok(SampleSurface(body, 262144, 10)).points;
  {
    std::vector<int32_t> idx;
    const double t = MedianMs(quick ? 1 : 3, [&] { idx = Ok(FarthestPointSample(big, 65536, {})); });
    std::printf("fps_tree     262144 -> 65536: %.1f ms\n", t);
    if (naive) {
      std::vector<int32_t> ref;
      const double tn = MedianMs(1, [&] { ref = Ok(FarthestPointSampleNaive(big, 65536, 0)); });
      std::printf("fps_naive    262144 -> 65536: %.1f ms (identical=%d)\n", tn, ref == idx);
    } else {
      std::vector<int32_t> ref;
      const double tn = MedianMs(1, [&] { ref = Ok(FarthestPointSampleNaive(big, 2048, 0)); });
      std::printf("fps_naive    262144 -> 2048: %.1f ms (x32 extrapolates to %.0f ms for k=65536)\n", tn,
                  tn * 32);
    }
    Points mid = Gather(big, idx);
    std::vector<int32_t> idx2, ref2;
    const double t2 = MedianMs(reps, [&] { idx2 = Ok(FarthestPointSample(mid, 8192, {})); });
    const double t2n = MedianMs(1, [&] { ref2 = Ok(FarthestPointSampleNaive(mid, 8192, 0)); });
    std::printf("fps 65536 -> 8192: tree %.1f ms, naive %.1f ms (identical=%d)\n", t2, t2n, idx2 == ref2);
    Points small = Gather(mid, idx2);
    std::vector<int32_t> idx3;
    const double t3 = MedianMs(reps * 3, [&] { idx3 = Ok(FarthestPointSample(small, 2048, {})); });
    const double t3n = MedianMs(reps * 3, [&] { idx3 = Ok(FarthestPointSampleNaive(small, 2048, 0)); });
    std::printf("fps 8192 -> 2048: tree %.2f ms, naive %.2f ms\n", t3, t3n);

    // 3) HPR on 65536 points from a viewpoint in front.
    const double diag = ComputeAabb(body).Diagonal();
    std::vector<int32_t> vis;
    const double th = MedianMs(reps, [&] { vis = Ok(VisiblePointIndices(mid, Eigen::Vector3d(diag, 0, diag))); });
    std::printf("hpr 65536 points: %.1f ms (%zu visible)\n", th, vis.size());
  }

  // 4) The whole canonical-cloud pipeline of method.md section 4 for one
  // object: 8192*32 points per part (2 parts), FPS to 65536, HPR from three
  // viewpoints, FPS to 8192.
  {
    const double t0 = NowMs();
    Points all = Ok(SampleSurface(body, 8192 * 32, 21)).points;
    const Points d = Ok(SampleSurface(door, 8192 * 32, 22)).points;
    all.insert(all.end(), d.begin(), d.end());
    const double t1 = NowMs();
    const Points p65 = Gather(all, Ok(FarthestPointSample(all, 65536, {})));
    const double t2 = NowMs();
    Eigen::Vector3d lo = ComputeAabb(body).min, hi = ComputeAabb(body).max;
    const double D = (hi - lo).norm();
    const std::vector<int32_t> vis = Ok(VisiblePointIndicesUnion(
        p65, {Eigen::Vector3d(D, 0, D), Eigen::Vector3d(D, D, D), Eigen::Vector3d(D, -D, D)}));
    const double t3 = NowMs();
    const Points pv = Gather(p65, vis);
    const std::vector<int32_t> f = Ok(FarthestPointSample(pv, std::min<int64_t>(8192, pv.size()), {}));
    const double t4 = NowMs();
    std::printf("pipeline (2 x 262144 sampled -> 65536 -> %zu visible -> %zu): sample %.0f ms, fps %.0f ms, "
                "hpr x3 %.0f ms, fps %.0f ms, total %.0f ms\n",
                pv.size(), f.size(), t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0);
  }
  return 0;
}
