// Fuzz target of the PartNet-Mobility loader (assets/partnet_loader.h).
//
// Input: the text of mobility.urdf, optionally followed by sections that
// replace the other files of the object directory:
//   <mobility.urdf text>
//   %%semantics          (a line of its own; the rest up to the next section
//   <semantics.txt>       is semantics.txt; default: "link_0 hinge
//   %%object_json         rotation_door", "link_1 slider drawer")
//   <e2eaff_object.json> (default: no such file)
// The object directory (a fresh temporary directory per process) holds fixed
// small meshes: textured_objs/body.obj, door.obj, handle.obj, drawer.obj.
// Checks, for every object the loader accepts: at least one task object; a
// unit, finite joint axis; a finite q_open_limit > 0; a finite joint pose and
// handle; meshes with valid indices and finite vertices; a 64-hex-digit
// content hash.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "assets/partnet_loader.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kSemanticsMarker = "\n%%semantics\n";
constexpr std::string_view kObjectJsonMarker = "\n%%object_json\n";
constexpr std::string_view kDefaultSemantics = "link_0 hinge rotation_door\nlink_1 slider drawer\n";

void WriteOrDie(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  FuzzCheck(static_cast<bool>(out), absl::StrCat("cannot write ", path));
}

void WriteBox(const std::string& path, const Eigen::Vector3d& center, const Eigen::Vector3d& half) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = center;
  const absl::Status st = geometry::WriteObjFile(path, geometry::MakeBoxMesh(half, pose), "box");
  FuzzCheck(st.ok(), std::string(st.message()));
}

// The object directory, made once per process and removed at exit.
const std::string& ObjectDir() {
  static const std::string* const dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = absl::StrCat(tmp && *tmp ? tmp : "/tmp", "/e2eaff_fuzz_partnet_XXXXXX");
    FuzzCheck(::mkdtemp(pattern.data()) != nullptr, "mkdtemp failed");
    auto* d = new std::string(pattern + "/object");
    fs::create_directories(*d + "/textured_objs");
    WriteBox(*d + "/textured_objs/body.obj", {0, 0.5, 0.3}, {0.5, 0.5, 0.3});
    WriteBox(*d + "/textured_objs/door.obj", {-0.45, 0.5, 0.0}, {0.45, 0.45, 0.01});
    WriteBox(*d + "/textured_objs/handle.obj", {-0.8, 0.5, -0.05}, {0.01, 0.06, 0.01});
    WriteBox(*d + "/textured_objs/drawer.obj", {0, 0.1, -0.01}, {0.3, 0.05, 0.01});
    static const std::string root = pattern;
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(root, ec);
    });
    return d;
  }();
  return *dir;
}

bool Finite(const Eigen::Isometry3d& pose) { return pose.matrix().allFinite(); }

void CheckGeometry(const assets::PartGeometry& g, const std::string& what) {
  for (const assets::PartMesh& m : g.meshes) {
    geometry::TriangleMesh mesh{m.vertices, m.triangles};
    const absl::Status valid = geometry::ValidateMesh(mesh);
    FuzzCheck(valid.ok(), absl::StrCat(what, " mesh '", m.name, "': ", valid.message()));
  }
  for (const assets::CollisionBox& b : g.boxes) {
    FuzzCheck(Finite(b.box_in_frame) && b.half_extents_m.allFinite(), absl::StrCat(what, " box is not finite"));
  }
}

}  // namespace

int PartNetUrdfTarget(const uint8_t* data, size_t size) {
  const std::string& dir = ObjectDir();
  std::string_view input(reinterpret_cast<const char*>(data), size);
  std::string_view urdf = input, semantics = kDefaultSemantics, object_json;
  bool has_object_json = false;
  if (size_t at = input.find(kObjectJsonMarker); at != std::string_view::npos) {
    object_json = input.substr(at + kObjectJsonMarker.size());
    has_object_json = true;
    input = input.substr(0, at);
    urdf = input;
  }
  if (size_t at = input.find(kSemanticsMarker); at != std::string_view::npos) {
    semantics = input.substr(at + kSemanticsMarker.size());
    urdf = input.substr(0, at);
  }
  WriteOrDie(dir + "/mobility.urdf", urdf);
  WriteOrDie(dir + "/semantics.txt", semantics);
  std::error_code ec;
  if (has_object_json) {
    WriteOrDie(dir + "/e2eaff_object.json", object_json);
  } else {
    fs::remove(dir + "/e2eaff_object.json", ec);
  }

  absl::StatusOr<assets::ObjectLoadResult> loaded = assets::LoadPartNetObject(dir);
  if (!loaded.ok()) return 0;
  FuzzCheck(!loaded->objects.empty(), "accepted object has no task object");
  for (const assets::TaskObject& t : loaded->objects) {
    const std::string what = absl::StrCat("target '", t.target_link, "'");
    FuzzCheck(t.joint_axis.allFinite() && std::fabs(t.joint_axis.norm() - 1.0) < 1e-6,
              absl::StrCat(what, ": joint axis is not a unit vector"));
    FuzzCheck(std::isfinite(t.q_open_limit) && t.q_open_limit > 0,
              absl::StrCat(what, ": q_open_limit = ", t.q_open_limit));
    FuzzCheck(Finite(t.joint_in_object), absl::StrCat(what, ": joint pose is not finite"));
    FuzzCheck(t.handle_in_part.allFinite(), absl::StrCat(what, ": handle is not finite"));
    FuzzCheck(t.bounds_min_in_object.allFinite() && t.bounds_max_in_object.allFinite(),
              absl::StrCat(what, ": bounds are not finite"));
    FuzzCheck(t.open_dir == 1.0 || t.open_dir == -1.0, absl::StrCat(what, ": open_dir = ", t.open_dir));
    FuzzCheck(t.content_hash.size() == 64, absl::StrCat(what, ": content hash '", t.content_hash, "'"));
    FuzzCheck(Finite(t.PartInObject(t.q_open_limit)), absl::StrCat(what, ": open pose is not finite"));
    CheckGeometry(t.body, what + " body");
    CheckGeometry(t.target, what + " target");
  }
  return 0;
}

}  // namespace e2eaff::fuzz
