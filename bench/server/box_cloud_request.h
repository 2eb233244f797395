// A cabinet-sized Affordance.Query for the query benchmarks (query_bench,
// bench/soak/query_probe): n points on the faces of a 0.6 x 0.5 x 0.8 m box
// centred on the origin of the object's frame (m), from a seeded RNG.
#pragma once

#include <cstdint>
#include <random>

#include "e2eaff/v1/affordance.pb.h"

namespace e2eaff::bench {

inline v1::QueryRequest BoxCloudRequest(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  v1::QueryRequest r;
  r.mutable_points()->add_shape(n);
  r.mutable_points()->add_shape(3);
  const float size_m[3] = {0.6f, 0.5f, 0.8f};
  for (int i = 0; i < n; ++i) {
    float p[3] = {u(rng) * size_m[0], u(rng) * size_m[1], u(rng) * size_m[2]};
    const int face = i % 3;
    p[face] = (u(rng) < 0 ? -0.5f : 0.5f) * size_m[face];
    for (float v : p) r.mutable_points()->add_values(v);
  }
  return r;
}

}  // namespace e2eaff::bench
