// Mesh and point-cloud files for `e2eaffctl query-affordance`: which reader
// a path takes, and the meshes of every format Debian's assimp imports.
//
// Contract:
//  - InputKindOf(path): by extension (case-insensitive): .obj -> kObj (the
//    project's strict OBJ reader, geometry/obj_io.h, kept for its groups and
//    exact errors); .pcd -> kPcdCloud; .ply -> kPlyCloud when its header has
//    no face element with faces (vertices only: a scan), else kAssimpMesh;
//    anything else -> kAssimpMesh (STL, glTF 2 / GLB, COLLADA, FBX, 3MF, OFF,
//    ...; assimp names what it cannot read).
//  - ImportMeshGroups(path): the file's meshes through assimp (triangulated,
//    node transforms applied, points and lines dropped), one group per mesh
//    named after the mesh (or "mesh<i>" when unnamed), in the file's own
//    units and axes. NOT_FOUND / INVALID_ARGUMENT naming the file and
//    assimp's reason; a file with no triangles is an error.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/mesh.h"

namespace e2eaff::cli {

enum class InputKind { kObj, kPcdCloud, kPlyCloud, kAssimpMesh };

absl::StatusOr<InputKind> InputKindOf(const std::string& path);

struct NamedMesh {
  std::string name;
  geometry::TriangleMesh mesh;
};

absl::StatusOr<std::vector<NamedMesh>> ImportMeshGroups(const std::string& path);

}  // namespace e2eaff::cli
