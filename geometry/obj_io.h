// Wavefront OBJ reading and writing.
//
// Reading (ReadObjFile / ParseObj):
//  - Supported statements: `v x y z [r g b]` (vertex colours in [0,1] kept when
//    given), `vt`, `vn` (parsed and validated, not stored), `f` with `v`,
//    `v/vt`, `v//vn`, `v/vt/vn` corners, positive (1-based) and negative
//    (relative) indices, polygons of >= 3 corners (fan-triangulated from the
//    first corner), `o NAME` and `g NAME` (each starts a new group named by
//    the rest of the line, "default" if empty; an o/g right after another
//    with no faces between just renames that group, so "o Cube / g Cube_mat"
//    gives one group "Cube_mat"; faces before any o/g go to a group named
//    "default"; groups without faces are dropped). `mtllib`, `usemtl`, `s`,
//    `vp`, `cstype` and the other free-form/display statements, and `#`
//    comments, are ignored; any other statement keyword is an error. CRLF
//    line endings and trailing '\' continuations are accepted. Indices must
//    refer to elements defined earlier in the file (as the format says).
//    `v x y z w` (4 numbers) is accepted and w ignored.
//  - Each group has its own compact vertex array (only the vertices its faces
//    use, in file order).
//  - Errors (absl::InvalidArgumentError, message "PATH:LINE: problem"):
//    unparsable numbers, NaN/inf coordinates, a face with < 3 corners, index 0
//    or out of range (naming the index and the count defined so far), wrong
//    number count on `v` (3, 4 or 6), `vt` (1-3) or `vn` (3), unknown
//    statements. File-level errors name the file (and the
//    first line of the offending kind): empty file, no faces at all (e.g. only
//    points `p` or lines `l`), only degenerate faces. NotFound for a missing file.
//  - Degenerate faces (a triangle with a repeated vertex, or with area
//    <= 1e-12 * (longest edge)^2, i.e. zero area up to rounding) are DROPPED and
//    counted in ObjModel::degenerate_triangles_dropped (with the first line in
//    first_degenerate_line); real scanned/CAD meshes contain them routinely. A
//    file whose faces are all degenerate is an error.
// Writing (FormatObj / WriteObjFile): deterministic bytes: "o NAME" per group,
// then `v` lines with "%.9g" coordinates (and "%.6g" colours if present),
// then 1-based `f a b c` lines with "\n" endings, groups in order, no comments
// beyond one header line "# e2eaff\n". Round-trips through ParseObj.
// Thread-compatible; no global state.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "geometry/mesh.h"

namespace e2eaff::geometry {

struct ObjGroup {
  std::string name;
  TriangleMesh mesh;
  // Empty, or one RGB colour in [0,1] per mesh vertex (only when every vertex
  // the group uses had a colour in the file).
  std::vector<Eigen::Vector3f> vertex_colors;
};

struct ObjModel {
  std::vector<ObjGroup> groups;
  int degenerate_triangles_dropped = 0;
  int first_degenerate_line = 0;  // 0 if none dropped.

  // All groups concatenated into one mesh (group order).
  TriangleMesh Merged() const;
  double SurfaceArea() const;
  Aabb ComputeAabb() const;
};

// Parses OBJ text; `source_name` is used in error messages (e.g. the path).
absl::StatusOr<ObjModel> ParseObj(std::string_view text, std::string_view source_name);
absl::StatusOr<ObjModel> ReadObjFile(const std::string& path);

std::string FormatObj(const ObjModel& model);
absl::Status WriteObjFile(const std::string& path, const ObjModel& model);
// Convenience: one group named `name`.
absl::Status WriteObjFile(const std::string& path, const TriangleMesh& mesh,
                          const std::string& name = "mesh");

}  // namespace e2eaff::geometry
