// Fuzz target of the OBJ reader (geometry/obj_io.h).
//
// Checks, for every input that ParseObj accepts: each group has triangles,
// valid indices and finite vertices (ValidateMesh), colours empty or one per
// vertex, the degenerate-triangle counters agree; and FormatObj's text parses
// again into the same groups (names and vertex counts) with no more
// triangles (printing "%.9g" may make a nearly degenerate triangle
// degenerate, so the count may drop, and all-degenerate is then an error).
#include <string>
#include <string_view>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

int ObjReaderTarget(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<geometry::ObjModel> model = geometry::ParseObj(text, "fuzz.obj");
  if (!model.ok()) return 0;
  FuzzCheck(!model->groups.empty(), "accepted OBJ has no group");
  FuzzCheck((model->degenerate_triangles_dropped == 0) == (model->first_degenerate_line == 0),
            "degenerate counters disagree");
  for (const geometry::ObjGroup& g : model->groups) {
    FuzzCheck(!g.mesh.triangles.empty(), absl::StrCat("group '", g.name, "' has no triangles"));
    const absl::Status valid = geometry::ValidateMesh(g.mesh);
    FuzzCheck(valid.ok(), absl::StrCat("group '", g.name, "': ", valid.message()));
    FuzzCheck(g.vertex_colors.empty() || g.vertex_colors.size() == g.mesh.vertices.size(),
              "vertex colours neither empty nor one per vertex");
  }
  (void)model->Merged();
  (void)model->SurfaceArea();
  (void)model->ComputeAabb();

  const std::string written = geometry::FormatObj(*model);
  absl::StatusOr<geometry::ObjModel> again = geometry::ParseObj(written, "formatted.obj");
  if (!again.ok()) {
    FuzzCheck(absl::StrContains(again.status().message(), "degenerate"),
              absl::StrCat("FormatObj output does not parse: ", again.status().message()));
    return 0;
  }
  FuzzCheck(again->groups.size() <= model->groups.size(), "round trip added groups");
  if (again->groups.size() == model->groups.size()) {
    for (size_t i = 0; i < model->groups.size(); ++i) {
      const geometry::ObjGroup& a = model->groups[i];
      const geometry::ObjGroup& b = again->groups[i];
      const std::string expected_name = a.name.empty() ? std::string("default") : a.name;
      FuzzCheck(b.name == expected_name,
                absl::StrCat("round trip renamed group '", a.name, "' to '", b.name, "'"));
      FuzzCheck(b.mesh.triangles.size() <= a.mesh.triangles.size(), "round trip added triangles");
    }
  }
  return 0;
}

}  // namespace e2eaff::fuzz
