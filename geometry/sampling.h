// Area-weighted random sampling of points on a triangle mesh surface.
//
// Contract: SampleSurface draws exactly `num_points` points, each on a triangle
// chosen with probability area/total_area and uniformly inside it (sqrt
// barycentric mapping). Deterministic across platforms for a given seed: the
// generator is std::mt19937_64 and uniforms are made here from its 64-bit
// output (53 high bits -> double in [0,1)), never std::*_distribution.
// Output points are float, in the mesh's frame and units.
// Errors: InvalidArgument for num_points < 0, an invalid mesh (ValidateMesh),
// or zero total area (with num_points > 0).
// Thread-compatible (no shared state; each call owns its generator).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"
#include "geometry/mesh.h"

namespace e2eaff::geometry {

// Uniform double in [0, 1) from the 53 high bits of one 64-bit draw.
inline double UniformUnit(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

struct SurfaceSamples {
  Points points;
  std::vector<int32_t> triangle_index;  // triangle each point lies on.
};

absl::StatusOr<SurfaceSamples> SampleSurface(const TriangleMesh& mesh, int64_t num_points,
                                             uint64_t seed);

}  // namespace e2eaff::geometry
