#include "assets/partnet_loader.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "assets/content_hash.h"
#include "assets/subcategory.h"
#include "geometry/mesh.h"
#include "geometry/obj_io.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
using Eigen::Isometry3d;
using Eigen::Vector3d;

// Collects urdfdom's console_bridge messages while parsing.
class CaptureHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) messages.push_back(text);
  }
  std::vector<std::string> messages;
};

std::mutex& ConsoleMutex() {
  static std::mutex m;
  return m;
}

Isometry3d ToIso(const urdf::Pose& p, double scale) {
  Isometry3d t = Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  t.translation() = scale * Vector3d(p.position.x, p.position.y, p.position.z);
  return t;
}

Isometry3d Motion(const urdf::Joint& j, double q, double scale) {
  Isometry3d m = Isometry3d::Identity();
  Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
  if (axis.norm() < 1e-12) return m;
  axis.normalize();
  if (j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::CONTINUOUS) {
    m.linear() = Eigen::AngleAxisd(q, axis).toRotationMatrix();
  } else if (j.type == urdf::Joint::PRISMATIC) {
    m.translation() = scale * q * axis;
  }
  return m;
}

std::string JointTypeName(int t) {
  switch (t) {
    case urdf::Joint::REVOLUTE: return "revolute";
    case urdf::Joint::CONTINUOUS: return "continuous";
    case urdf::Joint::PRISMATIC: return "prismatic";
    case urdf::Joint::FLOATING: return "floating";
    case urdf::Joint::PLANAR: return "planar";
    case urdf::Joint::FIXED: return "fixed";
    default: return "unknown";
  }
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

struct LinkGeometry {
  std::vector<CollisionBox> boxes;     // link frame
  std::vector<PartMesh> meshes;        // link frame
  std::vector<bool> mesh_is_handle;
};

class ObjectReader {
 public:
  ObjectReader(std::string dir, double scale) : dir_(std::move(dir)), scale_(scale) {}

  absl::StatusOr<const geometry::TriangleMesh*> Mesh(const std::string& filename) {
    auto it = cache_.find(filename);
    if (it != cache_.end()) return &it->second;
    std::string rel = filename;
    if (absl::StartsWith(rel, "file://")) rel = rel.substr(7);
    if (rel.empty() || rel[0] == '/' || absl::StrContains(rel, "..") ||
        absl::StartsWith(rel, "package://")) {
      return absl::InvalidArgumentError(absl::StrCat("mesh filename '", filename,
                                                     "' must be a relative path inside the object directory"));
    }
    const std::string path = dir_ + "/" + rel;
    if (!fs::is_regular_file(path)) {
      return absl::NotFoundError(absl::StrCat("missing mesh file '", rel, "'"));
    }
    absl::StatusOr<geometry::ObjModel> model = geometry::ReadObjFile(path);
    if (!model.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("mesh '", rel, "': ", model.status().message()));
    }
    geometry::TriangleMesh merged = model->Merged();
    if (merged.triangles.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("mesh '", rel, "' is empty (no triangles)"));
    }
    files_.push_back(rel);
    return &cache_.emplace(filename, std::move(merged)).first->second;
  }

  absl::StatusOr<LinkGeometry> Geometry(const urdf::Link& link) {
    LinkGeometry g;
    auto add_mesh = [&](const urdf::Geometry& geom, const urdf::Pose& origin, const std::string& name,
                        bool* added) -> absl::Status {
      if (geom.type != urdf::Geometry::MESH) return absl::OkStatus();
      const auto& m = static_cast<const urdf::Mesh&>(geom);
      absl::StatusOr<const geometry::TriangleMesh*> mesh = Mesh(m.filename);
      if (!mesh.ok()) return mesh.status();
      const Isometry3d pose = ToIso(origin, scale_);
      const Vector3d s = scale_ * Vector3d(m.scale.x, m.scale.y, m.scale.z);
      PartMesh pm;
      pm.name = name.empty() ? fs::path(m.filename).stem().string() : name;
      pm.vertices.reserve((*mesh)->vertices.size());
      for (const Vector3d& v : (*mesh)->vertices) pm.vertices.push_back(pose * v.cwiseProduct(s));
      pm.triangles = (*mesh)->triangles;
      if (s.x() * s.y() * s.z() < 0) {
        for (Eigen::Vector3i& t : pm.triangles) std::swap(t[1], t[2]);
      }
      g.meshes.push_back(std::move(pm));
      g.mesh_is_handle.push_back(absl::StrContains(Lower(name), "handle") ||
                                 absl::StrContains(Lower(m.filename), "handle"));
      *added = true;
      return absl::OkStatus();
    };
    bool any_visual_mesh = false;
    for (const auto& v : link.visual_array) {
      if (!v || !v->geometry) continue;
      if (absl::Status s = add_mesh(*v->geometry, v->origin, v->name, &any_visual_mesh); !s.ok()) {
        return absl::Status(s.code(), absl::StrCat("link '", link.name, "' visual '", v->name, "': ", s.message()));
      }
    }
    for (const auto& c : link.collision_array) {
      if (!c || !c->geometry) continue;
      if (c->geometry->type == urdf::Geometry::BOX) {
        const auto& b = static_cast<const urdf::Box&>(*c->geometry);
        const Vector3d dim(b.dim.x, b.dim.y, b.dim.z);
        if (!(dim.allFinite() && dim.minCoeff() > 0)) {
          return absl::InvalidArgumentError(absl::StrCat("link '", link.name, "' collision '", c->name,
                                                         "': box size must be positive, got ", dim.x(), " ",
                                                         dim.y(), " ", dim.z()));
        }
        CollisionBox box;
        box.box_in_frame = ToIso(c->origin, scale_);
        box.half_extents_m = 0.5 * scale_ * dim;
        g.boxes.push_back(box);
      } else if (c->geometry->type == urdf::Geometry::MESH) {
        // Collision meshes are read (so missing files are reported) and used
        // as the surface only when the link has no visual mesh.
        const auto& m = static_cast<const urdf::Mesh&>(*c->geometry);
        if (any_visual_mesh) {
          absl::StatusOr<const geometry::TriangleMesh*> mesh = Mesh(m.filename);
          if (!mesh.ok()) {
            return absl::Status(mesh.status().code(), absl::StrCat("link '", link.name, "' collision '", c->name,
                                                                   "': ", mesh.status().message()));
          }
        } else {
          bool dummy = false;
          if (absl::Status s = add_mesh(*c->geometry, c->origin, c->name, &dummy); !s.ok()) {
            return absl::Status(s.code(), absl::StrCat("link '", link.name, "' collision '", c->name, "': ",
                                                       s.message()));
          }
        }
      }
    }
    return g;
  }

  std::vector<std::string>& files() { return files_; }

 private:
  std::string dir_;
  double scale_;
  std::map<std::string, geometry::TriangleMesh> cache_;
  std::vector<std::string> files_;
};

void AppendGeometry(const LinkGeometry& g, const Isometry3d& link_in_frame, PartGeometry* out,
                    std::vector<Vector3d>* handle_centres) {
  for (const CollisionBox& b : g.boxes) {
    CollisionBox t = b;
    t.box_in_frame = link_in_frame * b.box_in_frame;
    out->boxes.push_back(t);
  }
  for (size_t i = 0; i < g.meshes.size(); ++i) {
    PartMesh m = g.meshes[i];
    for (Vector3d& v : m.vertices) v = link_in_frame * v;
    if (handle_centres && g.mesh_is_handle[i] && !m.vertices.empty()) {
      Vector3d lo = m.vertices[0], hi = m.vertices[0];
      for (const Vector3d& v : m.vertices) {
        lo = lo.cwiseMin(v);
        hi = hi.cwiseMax(v);
      }
      handle_centres->push_back(0.5 * (lo + hi));
    }
    out->meshes.push_back(std::move(m));
  }
}

void ExtendBounds(const PartGeometry& g, const Isometry3d& frame_in_object, Vector3d* lo, Vector3d* hi) {
  for (const PartMesh& m : g.meshes) {
    for (const Vector3d& v : m.vertices) {
      const Vector3d p = frame_in_object * v;
      *lo = lo->cwiseMin(p);
      *hi = hi->cwiseMax(p);
    }
  }
  for (const CollisionBox& b : g.boxes) {
    for (int c = 0; c < 8; ++c) {
      const Vector3d corner((c & 1 ? 1 : -1) * b.half_extents_m.x(), (c & 2 ? 1 : -1) * b.half_extents_m.y(),
                            (c & 4 ? 1 : -1) * b.half_extents_m.z());
      const Vector3d p = frame_in_object * (b.box_in_frame * corner);
      *lo = lo->cwiseMin(p);
      *hi = hi->cwiseMax(p);
    }
  }
}

// Adds effort="0" / velocity="0" to every <limit ...> tag that lacks them.
std::string FillLimitDefaults(const std::string& xml) {
  std::string out;
  out.reserve(xml.size() + 64);
  size_t pos = 0;
  while (true) {
    const size_t start = xml.find("<limit", pos);
    if (start == std::string::npos || start + 6 >= xml.size()) break;
    const char next = xml[start + 6];
    const size_t end = xml.find('>', start);
    if (end == std::string::npos) break;
    out.append(xml, pos, start + 6 - pos);
    if (next == ' ' || next == '\t' || next == '\n' || next == '\r' || next == '/' || next == '>') {
      const std::string tag = xml.substr(start, end - start);
      if (tag.find("effort") == std::string::npos) out += " effort=\"0\"";
      if (tag.find("velocity") == std::string::npos) out += " velocity=\"0\"";
    }
    pos = start + 6;
  }
  out.append(xml, pos, std::string::npos);
  return out;
}

absl::Status ObjectError(const std::string& dir, const absl::Status& s) {
  return absl::Status(s.code(), absl::StrCat("object '", dir, "': ", s.message()));
}

}  // namespace

absl::StatusOr<ObjectLoadResult> LoadPartNetObject(const std::string& object_dir_in,
                                                   const LoaderOptions& options) {
  std::error_code ec;
  const std::string dir = fs::absolute(object_dir_in, ec).lexically_normal().string();
  if (!fs::is_directory(dir)) {
    return absl::NotFoundError(absl::StrCat("object '", object_dir_in, "': not a directory"));
  }
  const std::string object_name = fs::path(dir).filename().string();
  std::vector<std::string> files = {"mobility.urdf", "semantics.txt"};
  absl::StatusOr<std::string> xml = ReadFileToString(dir + "/mobility.urdf");
  if (!xml.ok()) return ObjectError(dir, absl::NotFoundError("missing mobility.urdf"));
  absl::StatusOr<std::string> sem_text = ReadFileToString(dir + "/semantics.txt");
  if (!sem_text.ok()) return ObjectError(dir, absl::NotFoundError("missing semantics.txt"));

  // Optional metadata of generated objects.
  double scale = options.scale;
  Subcategory subcategory = Subcategory::kUnknown;
  if (fs::is_regular_file(dir + "/e2eaff_object.json")) {
    files.push_back("e2eaff_object.json");
    absl::StatusOr<std::string> text = ReadFileToString(dir + "/e2eaff_object.json");
    if (!text.ok()) return ObjectError(dir, text.status());
    nlohmann::json meta = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
    if (meta.is_discarded() || !meta.is_object()) {
      return ObjectError(dir, absl::InvalidArgumentError("e2eaff_object.json is not a JSON object"));
    }
    if (meta.contains("subcategory") && meta["subcategory"].is_string()) {
      absl::StatusOr<Subcategory> s = ParseSubcategory(meta["subcategory"].get<std::string>());
      if (!s.ok()) return ObjectError(dir, absl::InvalidArgumentError(absl::StrCat("e2eaff_object.json: ", s.status().message())));
      subcategory = *s;
    }
    if (options.use_object_json_scale && meta.contains("scale")) {
      if (!meta["scale"].is_number() || !(meta["scale"].get<double>() > 0)) {
        return ObjectError(dir, absl::InvalidArgumentError("e2eaff_object.json: 'scale' must be a positive number"));
      }
      scale = meta["scale"].get<double>();
    }
  }
  if (!(scale > 0 && std::isfinite(scale))) {
    return ObjectError(dir, absl::InvalidArgumentError(absl::StrCat("scale must be positive, got ", scale)));
  }

  // PartNet-Mobility writes <limit lower upper/> without effort / velocity,
  // which urdfdom rejects; those attributes do not matter here, so missing
  // ones are filled with 0 before parsing.
  const std::string patched_xml = FillLimitDefaults(*xml);
  urdf::ModelInterfaceSharedPtr model;
  std::vector<std::string> parse_messages;
  {
    // The handler is never destroyed: console_bridge remembers the previous
    // handler for restorePreviousOutputHandler(), which must not dangle.
    std::lock_guard<std::mutex> lock(ConsoleMutex());
    static CaptureHandler* const handler = new CaptureHandler;
    handler->messages.clear();
    console_bridge::OutputHandler* previous = console_bridge::getOutputHandler();
    console_bridge::useOutputHandler(handler);
    try {
      model = urdf::parseURDF(patched_xml);
    } catch (const std::exception& e) {
      handler->messages.push_back(e.what());
      model.reset();
    }
    console_bridge::useOutputHandler(previous);
    parse_messages.swap(handler->messages);
  }
  if (!model) {
    return ObjectError(dir, absl::InvalidArgumentError(absl::StrCat(
                                "mobility.urdf rejected by the URDF parser: ",
                                parse_messages.empty() ? "(no message)" : absl::StrJoin(parse_messages, "; "))));
  }

  // semantics.txt: "link joint_type semantic" per line.
  std::map<std::string, std::pair<std::string, std::string>> semantics;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(*sem_text, '\n')) {
    ++line_no;
    std::vector<std::string> f = absl::StrSplit(line, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
    if (f.empty()) continue;
    if (f.size() != 3) {
      return ObjectError(dir, absl::InvalidArgumentError(absl::StrCat(
                                  "semantics.txt:", line_no, ": expected 'link joint_type semantic', got '",
                                  line, "'")));
    }
    if (!model->getLink(f[0])) {
      return ObjectError(dir, absl::InvalidArgumentError(absl::StrCat("semantics.txt:", line_no, ": link '", f[0],
                                                                      "' is not in mobility.urdf")));
    }
    semantics[f[0]] = {f[1], f[2]};
  }

  // Geometry of every link (fails the object on a missing / empty mesh).
  ObjectReader reader(dir, scale);
  std::vector<urdf::LinkSharedPtr> links;
  model->getLinks(links);
  std::map<std::string, LinkGeometry> geometry;
  for (const auto& l : links) {
    absl::StatusOr<LinkGeometry> g = reader.Geometry(*l);
    if (!g.ok()) return ObjectError(dir, g.status());
    geometry[l->name] = std::move(*g);
  }
  for (const std::string& f : reader.files()) files.push_back(f);
  absl::StatusOr<std::string> hash = HashFiles(dir, files);
  if (!hash.ok()) return ObjectError(dir, hash.status());

  // Closed-state poses of every link in the object frame.
  std::map<std::string, Isometry3d> link_in_object;
  std::vector<std::string> order;  // parents before children
  std::vector<urdf::LinkConstSharedPtr> stack = {model->getRoot()};
  link_in_object[model->getRoot()->name] = Isometry3d::Identity();
  while (!stack.empty()) {
    urdf::LinkConstSharedPtr l = stack.back();
    stack.pop_back();
    order.push_back(l->name);
    for (const auto& child : l->child_links) {
      const urdf::Joint& j = *child->parent_joint;
      double q = 0.0;
      if (j.limits && (j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::PRISMATIC)) {
        q = std::clamp(0.0, std::min(j.limits->lower, j.limits->upper), std::max(j.limits->lower, j.limits->upper));
      }
      link_in_object[child->name] =
          link_in_object[l->name] * ToIso(j.parent_to_joint_origin_transform, scale) * Motion(j, q, scale);
      stack.push_back(child);
    }
  }
  auto descendants = [&](const std::string& name) {
    std::vector<std::string> out;
    std::vector<urdf::LinkConstSharedPtr> st = {model->getLink(name)};
    while (!st.empty()) {
      auto l = st.back();
      st.pop_back();
      out.push_back(l->name);
      for (const auto& c : l->child_links) st.push_back(c);
    }
    return out;
  };

  ObjectLoadResult result;
  for (const auto& entry : semantics) {
    // Named copies, not a structured binding: C++17 lambdas (problem below)
    // cannot capture bindings, which clang rejects.
    const std::string& link_name = entry.first;
    const std::pair<std::string, std::string>& sem = entry.second;
    const bool is_door = sem.first == "hinge" && sem.second == "rotation_door";
    const bool is_drawer = sem.first == "slider" && sem.second == "drawer";
    if (!is_door && !is_drawer) continue;
    if (!options.only_link.empty() && link_name != options.only_link) continue;
    auto problem = [&](const std::string& why) {
      result.problems.push_back(absl::StrCat("object '", dir, "' link '", link_name, "': ", why));
    };
    urdf::LinkConstSharedPtr link = model->getLink(link_name);
    if (!link->parent_joint) {
      problem("target link has no parent joint (it is the root)");
      continue;
    }
    const urdf::Joint& j = *link->parent_joint;
    const int want = is_door ? urdf::Joint::REVOLUTE : urdf::Joint::PRISMATIC;
    if (j.type != want) {
      problem(absl::StrCat("semantics '", sem.first, " ", sem.second, "' needs a ",
                           is_door ? "revolute" : "prismatic", " joint, but joint '", j.name, "' is ",
                           JointTypeName(j.type), " (unsupported joint type for a target)"));
      continue;
    }
    if (!j.limits) {
      problem(absl::StrCat("joint '", j.name, "' has no <limit>"));
      continue;
    }
    const double lo = j.limits->lower, hi = j.limits->upper;
    if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi)) {
      problem(absl::StrCat("joint '", j.name, "' has a bad limit: lower=", lo, " upper=", hi,
                           " (need finite lower < upper)"));
      continue;
    }
    Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
    if (!axis.allFinite() || axis.norm() < 1e-9) {
      problem(absl::StrCat("joint '", j.name, "' has a zero or non-finite axis"));
      continue;
    }
    axis.normalize();
    if (is_door && (hi - lo) > 2 * 3.14159265358979323846 + 1e-9) {
      problem(absl::StrCat("joint '", j.name, "' has a bad limit: range ", hi - lo, " rad exceeds 2*pi"));
      continue;
    }
    const bool closed_at_lower = std::abs(lo) <= std::abs(hi);
    const double q_closed = closed_at_lower ? lo : hi;

    TaskObject t;
    t.object_name = object_name;
    t.id = absl::StrCat(object_name, "_", link_name);
    t.target_link = link_name;
    t.asset_dir = dir;
    t.content_hash = *hash;
    t.subcategory = subcategory;
    t.joint_kind = is_door ? JointKind::kRevolute : JointKind::kPrismatic;
    const Isometry3d parent_in_object = link_in_object[j.parent_link_name];
    t.joint_in_object =
        parent_in_object * ToIso(j.parent_to_joint_origin_transform, scale) * Motion(j, q_closed, scale);
    t.joint_axis = closed_at_lower ? axis : Vector3d(-axis);
    t.q_open_limit = (hi - lo) * (is_door ? 1.0 : scale);
    // Target geometry: link + descendants in the part frame.
    const Isometry3d object_in_part = t.joint_in_object.inverse();
    std::vector<Vector3d> handle_centres;
    const std::vector<std::string> moving = descendants(link_name);
    for (const std::string& d : moving) {
      AppendGeometry(geometry[d], object_in_part * link_in_object[d], &t.target, &handle_centres);
    }
    if (t.target.meshes.empty() && t.target.boxes.empty()) {
      problem("target link has no geometry (no visual or collision element)");
      continue;
    }
    for (const std::string& name : order) {
      if (std::find(moving.begin(), moving.end(), name) != moving.end()) continue;
      AppendGeometry(geometry[name], link_in_object[name], &t.body, nullptr);
    }
    if (!handle_centres.empty()) {
      t.has_handle = true;
      Vector3d sum = Vector3d::Zero();
      for (const Vector3d& c : handle_centres) sum += c;
      t.handle_in_part = sum / static_cast<double>(handle_centres.size());
    }
    if (is_door) {
      const double up = (t.joint_in_object.linear() * t.joint_axis).z();
      t.open_dir = up < 0 ? -1.0 : 1.0;
    } else {
      t.open_dir = 1.0;
    }
    Vector3d blo = Vector3d::Constant(std::numeric_limits<double>::infinity());
    Vector3d bhi = -blo;
    ExtendBounds(t.body, Isometry3d::Identity(), &blo, &bhi);
    ExtendBounds(t.target, t.joint_in_object, &blo, &bhi);
    t.bounds_min_in_object = blo;
    t.bounds_max_in_object = bhi;
    result.objects.push_back(std::move(t));
  }
  if (result.objects.empty()) {
    if (!options.only_link.empty() && result.problems.empty()) {
      return ObjectError(dir, absl::NotFoundError(absl::StrCat(
                                  "link '", options.only_link,
                                  "' is not a target link (semantics 'hinge rotation_door' or 'slider drawer')")));
    }
    return ObjectError(dir, absl::InvalidArgumentError(
                                result.problems.empty()
                                    ? std::string("no target link (semantics 'hinge rotation_door' or 'slider drawer')")
                                    : absl::StrCat("no usable target link: ", absl::StrJoin(result.problems, "; "))));
  }
  return result;
}

absl::StatusOr<DirectoryLoadResult> LoadPartNetDirectory(const std::string& root,
                                                         const LoaderOptions& options) {
  if (!fs::is_directory(root)) return absl::NotFoundError(absl::StrCat("'", root, "' is not a directory"));
  std::vector<std::string> dirs;
  for (const auto& e : fs::directory_iterator(root)) {
    if (e.is_directory() && fs::is_regular_file(e.path() / "mobility.urdf")) dirs.push_back(e.path().string());
  }
  std::sort(dirs.begin(), dirs.end());
  DirectoryLoadResult out;
  for (const std::string& d : dirs) {
    absl::StatusOr<ObjectLoadResult> r = LoadPartNetObject(d, options);
    if (!r.ok()) {
      out.problems.push_back({d, std::string(r.status().message())});
      continue;
    }
    for (TaskObject& t : r->objects) out.objects.push_back(std::move(t));
    for (std::string& p : r->problems) out.problems.push_back({d, std::move(p)});
  }
  return out;
}

}  // namespace e2eaff::assets
