// Triangle meshes and basic mesh measures.
//
// Contract: TriangleMesh holds vertex positions and triangles as 0-based
// vertex indices, counter-clockwise seen from outside (outward normal by the
// right-hand rule). Units are metres; the frame is whatever the producer says
// (a part's frame for assets). Functions here are pure and thread-compatible.
// Functions that take a mesh do not validate indices unless they return a
// Status; call ValidateMesh() on untrusted meshes first.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "geometry/aabb.h"

namespace e2eaff::geometry {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
};

// OK iff every index is in range and every coordinate is finite. The message
// names the first bad triangle / vertex index.
absl::Status ValidateMesh(const TriangleMesh& mesh);

// Sum of triangle areas (m^2).
double SurfaceArea(const TriangleMesh& mesh);
double TriangleArea(const TriangleMesh& mesh, int triangle_index);

// Box of the vertices (all of them, referenced or not).
Aabb ComputeAabb(const TriangleMesh& mesh);

// Appends `src` to `dst`, offsetting indices.
void AppendMesh(const TriangleMesh& src, TriangleMesh* dst);

// Vertices mapped by `pose` (triangles unchanged; orientation is preserved
// since poses are rigid).
TriangleMesh TransformMesh(const TriangleMesh& mesh, const Eigen::Isometry3d& pose);

// Watertight 2-manifold test: every undirected edge is used by exactly two
// triangles, once in each direction (consistent orientation), and no triangle
// repeats a vertex. Does not check self-intersection or non-manifold
// vertices (two closed parts touching in one vertex pass). Empty mesh -> false.
bool IsClosedManifold(const TriangleMesh& mesh);
// Same test, with the reason (first offending edge / triangle) on failure.
absl::Status CheckClosedManifold(const TriangleMesh& mesh);

// Signed volume (m^3) by the divergence theorem; positive for a closed mesh
// with outward orientation.
double SignedVolume(const TriangleMesh& mesh);

// A closed box of 8 vertices and 12 outward triangles, centred at the origin of
// the box frame with the given half extents, placed by `box_in_frame`.
TriangleMesh MakeBoxMesh(const Eigen::Vector3d& half_extents,
                         const Eigen::Isometry3d& box_in_frame = Eigen::Isometry3d::Identity());

}  // namespace e2eaff::geometry
