// `e2eaffctl query-affordance INPUT`: the affordance map of any mesh or point
// cloud from a running e2eaff-server (docs/QUERIES.md).
//
// Pipeline for a mesh: read it (OBJ with geometry/obj_io: polygons
// fan-triangulated, zero-area faces dropped and counted; every other format
// through assimp, cli/mesh_import.h), map it into the query frame (metres,
// z up, front +x: --units, --scale, --up, --front, then --transform), sample
// its surface area-weighted (oversample x N points), keep what --view sees
// (hidden-point removal: "front" = the training's three viewpoints), FPS to
// N points, mark the points of the target part (--part: a group / object /
// mesh name; default the whole mesh). A point cloud (PCD, vertex-only PLY)
// is taken as already partial: mapped, non-finite points dropped, FPS to N.
// Then send them to Affordance.Query and write the answer in the input's
// ORIGINAL coordinates: a PLY (score and mask as vertex properties, turbo colours), a
// JSON document and a multi-view PNG; print a summary.
// Exit codes: 0 done, 1 bad input data / server error, 2 usage.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "cli/client_options.h"
#include "cli/command.h"
#include "cli/map_picture.h"
#include "e2eaff/v1/affordance.grpc.pb.h"
#include "geometry/aabb.h"
#include "geometry/fps.h"
#include "geometry/obj_io.h"
#include "geometry/pcd_io.h"
#include "geometry/ply_io.h"
#include "geometry/visibility.h"
#include "cli/mesh_import.h"
#include "geometry/sampling.h"
#include "viz/colormap.h"
#include "viz/png.h"

namespace e2eaff::cli {
namespace {

namespace fs = std::filesystem;

constexpr int kMaxPoints = 16384;  // the wire contract's limit (affordance.proto)

struct QueryOptions {
  ClientOptions client;
  std::string mesh_path;
  std::string task;  // empty: the server's task
  int points = 2048;
  std::string part;
  std::string units = "m";
  double scale = 1.0;
  std::string up = "z";
  std::string front = "x";
  std::string transform;  // 16 numbers, row-major 4x4
  int oversample = 32;
  uint64_t seed = 0;
  std::string out_prefix;
  std::string ply_path, json_path, png_path;
  double max_mesh_mb = 512;
  int64_t max_triangles = 20'000'000;
  int panel_px = 360;
  std::string view;  // empty, "front" or "X,Y,Z"
};

int Fail(int code, const std::string& what) {
  std::cerr << "e2eaffctl query-affordance: error: " << what << "\n";
  return code;
}

absl::StatusOr<Eigen::Vector3d> ParseAxis(const std::string& s, const char* flag) {
  std::string a = s;
  double sign = 1;
  if (!a.empty() && (a[0] == '+' || a[0] == '-')) {
    sign = a[0] == '-' ? -1 : 1;
    a = a.substr(1);
  }
  if (a == "x" || a == "X") return Eigen::Vector3d(sign, 0, 0);
  if (a == "y" || a == "Y") return Eigen::Vector3d(0, sign, 0);
  if (a == "z" || a == "Z") return Eigen::Vector3d(0, 0, sign);
  return absl::InvalidArgumentError(absl::StrCat(flag, " '", s, "' is not an axis (x, y, z, -x, -y, -z)"));
}

absl::StatusOr<v1::Task> ParseTaskName(const std::string& name) {
  if (name.empty()) return v1::TASK_UNSPECIFIED;
  if (name == "close_door") return v1::TASK_CLOSE_DOOR;
  if (name == "open_door") return v1::TASK_OPEN_DOOR;
  if (name == "push_drawer") return v1::TASK_PUSH_DRAWER;
  if (name == "pull_drawer") return v1::TASK_PULL_DRAWER;
  return absl::InvalidArgumentError(
      absl::StrCat("--task '", name, "' is not a task; expected close_door, open_door, push_drawer or pull_drawer"));
}

std::string TaskLabel(v1::Task t) {
  switch (t) {
    case v1::TASK_CLOSE_DOOR: return "close_door";
    case v1::TASK_OPEN_DOOR: return "open_door";
    case v1::TASK_PUSH_DRAWER: return "push_drawer";
    case v1::TASK_PULL_DRAWER: return "pull_drawer";
    default: return "unspecified";
  }
}

// The affine map from mesh coordinates to the query frame.
absl::StatusOr<Eigen::Matrix4d> QueryFrameOf(const QueryOptions& o) {
  double unit = 1;
  if (o.units == "m") unit = 1;
  else if (o.units == "cm") unit = 0.01;
  else if (o.units == "mm") unit = 0.001;
  else if (o.units == "in") unit = 0.0254;
  else return absl::InvalidArgumentError(absl::StrCat("--units '", o.units, "' is not one of m, cm, mm, in"));
  if (!(std::isfinite(o.scale) && o.scale > 0)) return absl::InvalidArgumentError("--scale must be a finite number > 0");
  auto up = ParseAxis(o.up, "--up");
  if (!up.ok()) return up.status();
  auto front = ParseAxis(o.front, "--front");
  if (!front.ok()) return front.status();
  if (std::abs(up->dot(*front)) > 0.5) {
    return absl::InvalidArgumentError(absl::StrCat("--up ", o.up, " and --front ", o.front, " must be perpendicular"));
  }
  Eigen::Matrix3d r;
  r.row(0) = front->transpose();
  r.row(1) = up->cross(*front).transpose();
  r.row(2) = up->transpose();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r * (unit * o.scale);
  if (!o.transform.empty()) {
    std::vector<std::string> parts = absl::StrSplit(o.transform, absl::ByAnyChar(", "), absl::SkipEmpty());
    if (parts.size() != 16) {
      return absl::InvalidArgumentError(
          absl::StrCat("--transform needs 16 numbers (row-major 4x4), got ", parts.size()));
    }
    Eigen::Matrix4d t;
    for (int i = 0; i < 16; ++i) {
      char* end = nullptr;
      const double v = std::strtod(parts[i].c_str(), &end);
      if (end == parts[i].c_str() || *end != '\0' || !std::isfinite(v)) {
        return absl::InvalidArgumentError(absl::StrCat("--transform value ", i, " '", parts[i], "' is not a finite number"));
      }
      t(i / 4, i % 4) = v;
    }
    if (t.row(3).transpose() != Eigen::Vector4d(0, 0, 0, 1)) {
      return absl::InvalidArgumentError("--transform must be affine (last row 0 0 0 1)");
    }
    if (std::abs(t.topLeftCorner<3, 3>().determinant()) < 1e-12) {
      return absl::InvalidArgumentError("--transform is singular");
    }
    m = t * m;
  }
  return m;
}

Eigen::Vector3f Apply(const Eigen::Matrix4d& m, const Eigen::Vector3f& p) {
  return (m.topLeftCorner<3, 3>() * p.cast<double>() + m.topRightCorner<3, 1>()).cast<float>();
}

// "top/bottom, left/right (seen from the front), front/back" words of a point
// within a box of the query frame (front +x, z up, so +y is the viewer's right).
std::string Whereabouts(const geometry::Aabb& box, const Eigen::Vector3d& p) {
  const Eigen::Vector3d size = box.Size().cwiseMax(1e-12);
  const Eigen::Vector3d f = (p - box.min).cwiseQuotient(size);
  auto word = [](double t, const char* lo, const char* hi) -> std::string {
    return t < 0.33 ? lo : t > 0.67 ? hi : "middle";
  };
  return absl::StrCat(word(f.z(), "bottom", "top"), " / ", word(f.y(), "left", "right"), " / ",
                      word(f.x(), "back", "front"));
}


// What is sent: points in the query frame, the target mask, and the mesh in
// that frame for the picture (empty for a point cloud).
struct QueryCloud {
  std::string kind;  // "mesh" or "point cloud"
  geometry::Points points;
  std::vector<uint8_t> mask;
  int part_points = 0;
  geometry::TriangleMesh mesh;
};

// --view: none (the whole surface), "front" (the three viewpoints the
// training's canonical clouds were seen from) or "X,Y,Z" (one camera
// position in the query frame, metres).
struct ViewSpec {
  bool on = false;
  bool front = false;
  Eigen::Vector3d camera = Eigen::Vector3d::Zero();
};

absl::StatusOr<ViewSpec> ParseView(const std::string& v) {
  ViewSpec out;
  if (v.empty()) return out;
  out.on = true;
  if (v == "front") {
    out.front = true;
    return out;
  }
  std::vector<std::string> parts = absl::StrSplit(v, ',', absl::SkipEmpty());
  if (parts.size() != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("--view '", v, "' is neither 'front' nor a camera position X,Y,Z (metres, query frame)"));
  }
  for (int k = 0; k < 3; ++k) {
    char* end = nullptr;
    out.camera[k] = std::strtod(parts[k].c_str(), &end);
    if (end == parts[k].c_str() || *end != '\0' || !std::isfinite(out.camera[k])) {
      return absl::InvalidArgumentError(absl::StrCat("--view coordinate '", parts[k], "' is not a finite number"));
    }
  }
  return out;
}

// The viewpoints of --view in the query frame (front +x, z up): for "front"
// those of assets/canonical_cloud.cc around the box's centre, at one box
// diagonal.
std::vector<Eigen::Vector3d> Viewpoints(const ViewSpec& v, const geometry::Aabb& box) {
  if (!v.front) return {v.camera};
  const Eigen::Vector3d c = 0.5 * (box.min + box.max);
  const double d = box.Diagonal();
  return {c + Eigen::Vector3d(d, 0, d), c + Eigen::Vector3d(d, d, d), c + Eigen::Vector3d(d, -d, d)};
}

absl::StatusOr<std::vector<NamedMesh>> MeshGroupsOf(const QueryOptions& o, InputKind kind) {
  if (kind != InputKind::kObj) return ImportMeshGroups(o.mesh_path);
  auto model = geometry::ReadObjFile(o.mesh_path);
  if (!model.ok()) return model.status();
  if (model->degenerate_triangles_dropped > 0) {
    std::cerr << absl::StrFormat("e2eaffctl query-affordance: note: dropped %d zero-area faces (first at line %d)\n",
                                 model->degenerate_triangles_dropped, model->first_degenerate_line);
  }
  std::vector<NamedMesh> groups;
  for (auto& g : model->groups) groups.push_back({g.name, std::move(g.mesh)});
  return groups;
}

void WarnOfSize(const QueryOptions& o, double diag, const char* what) {
  if (diag < 0.02 || diag > 50) {
    std::cerr << absl::StrFormat(
        "e2eaffctl query-affordance: warning: the %s is %.3g m across after --units %s --scale %g; the method's "
        "objects are 0.3-2 m (is --units right?)\n",
        what, diag, o.units, o.scale);
  }
}

absl::StatusOr<QueryCloud> MeshInput(const QueryOptions& o, InputKind kind, const Eigen::Matrix4d& to_query,
                                     const ViewSpec& view) {
  auto groups = MeshGroupsOf(o, kind);
  if (!groups.ok()) return groups.status();
  // Merge groups, remembering which triangles belong to the part.
  geometry::TriangleMesh mesh;
  std::vector<uint8_t> tri_on_part;
  bool part_found = o.part.empty();
  double part_area = 0;
  std::vector<std::string> names;
  for (const auto& g : *groups) {
    names.push_back(g.name);
    const bool on = o.part.empty() || g.name == o.part;
    part_found |= on;
    geometry::AppendMesh(g.mesh, &mesh);
    tri_on_part.insert(tri_on_part.end(), g.mesh.triangles.size(), on ? 1 : 0);
    if (on) part_area += geometry::SurfaceArea(g.mesh);
  }
  if (!part_found) {
    return absl::InvalidArgumentError(absl::StrCat("--part '", o.part, "' is not a group or object of ", o.mesh_path,
                                                   "; it has: ", absl::StrJoin(names, ", ")));
  }
  if (static_cast<int64_t>(mesh.triangles.size()) > o.max_triangles) {
    return absl::InvalidArgumentError(absl::StrCat(o.mesh_path, " has ", mesh.triangles.size(),
                                                   " triangles, above --max-triangles ", o.max_triangles));
  }
  if (!(part_area > 0)) return absl::InvalidArgumentError(absl::StrCat("--part '", o.part, "' has no surface area"));
  // Into the query frame; sample there (area weights of the mapped mesh).
  QueryCloud out;
  out.kind = "mesh";
  out.mesh = mesh;
  for (auto& v : out.mesh.vertices) v = to_query.topLeftCorner<3, 3>() * v + to_query.topRightCorner<3, 1>();
  if (auto st = geometry::ValidateMesh(out.mesh); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(o.mesh_path, ": ", st.message()));
  }
  const geometry::Aabb q_box = geometry::ComputeAabb(out.mesh);
  const double diag = q_box.Diagonal();
  if (!(diag > 0) || !std::isfinite(diag)) return absl::InvalidArgumentError(absl::StrCat(o.mesh_path, ": the mesh has no extent"));
  WarnOfSize(o, diag, "mesh");
  const int64_t n_samples = std::max<int64_t>(static_cast<int64_t>(o.points) * o.oversample, o.points);
  auto samples = geometry::SampleSurface(out.mesh, n_samples, o.seed);
  if (!samples.ok()) return absl::InvalidArgumentError(absl::StrCat(o.mesh_path, ": ", samples.status().message()));
  // --view: only what a camera there sees (hidden-point removal, as the
  // training's clouds), then FPS among the visible samples.
  std::vector<int32_t> candidates(samples->points.size());
  std::iota(candidates.begin(), candidates.end(), 0);
  if (view.on) {
    auto vis = geometry::VisiblePointIndicesUnion(samples->points, Viewpoints(view, q_box));
    if (!vis.ok()) return absl::InvalidArgumentError(absl::StrCat("--view: ", vis.status().message()));
    if (static_cast<int>(vis->size()) < o.points) {
      return absl::InvalidArgumentError(absl::StrCat("--view ", o.view, ": only ", vis->size(), " of ", n_samples,
                                                     " samples are visible, fewer than --points ", o.points,
                                                     " (raise --oversample or move the camera)"));
    }
    candidates = *vis;
  }
  const geometry::Points visible = geometry::Gather(samples->points, candidates);
  auto sel = geometry::FarthestPointSample(visible, o.points);
  if (!sel.ok()) return sel.status();
  out.points = geometry::Gather(visible, *sel);
  out.mask.resize(out.points.size());
  for (size_t i = 0; i < sel->size(); ++i) {
    out.mask[i] = tri_on_part[samples->triangle_index[candidates[(*sel)[i]]]];
    out.part_points += out.mask[i];
  }
  if (out.part_points == 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--part '%s' got none of the %d points (%.2g%% of the surface%s); raise --points", o.part, o.points,
        100.0 * part_area / geometry::SurfaceArea(mesh), view.on ? ", or it is hidden from --view" : ""));
  }
  return out;
}

// A point cloud is taken as already partial (what a depth camera saw): no
// sampling and no hidden-point removal; FPS to --points when it has more.
absl::StatusOr<QueryCloud> PointCloudInput(const QueryOptions& o, InputKind kind, const Eigen::Matrix4d& to_query,
                                           const ViewSpec& view) {
  if (!o.part.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("--part needs a mesh with named groups; ", o.mesh_path,
                                                   " is a point cloud (the whole cloud is scored)"));
  }
  if (view.on) {
    return absl::InvalidArgumentError(absl::StrCat("--view applies to meshes; ", o.mesh_path,
                                                   " is a point cloud, taken as already seen from its camera"));
  }
  geometry::Points raw;
  if (kind == InputKind::kPcdCloud) {
    auto pcd = geometry::ReadPcdFile(o.mesh_path);
    if (!pcd.ok()) return pcd.status();
    if (pcd->dropped_nonfinite > 0) {
      std::cerr << "e2eaffctl query-affordance: note: dropped " << pcd->dropped_nonfinite
                << " points without a finite position (pixels without depth)\n";
    }
    raw = std::move(pcd->points);
  } else {
    auto ply = geometry::ReadPlyFile(o.mesh_path);
    if (!ply.ok()) return ply.status();
    for (const auto& p : ply->points)
      if (p.allFinite()) raw.push_back(p);
    if (raw.size() < ply->points.size()) {
      std::cerr << "e2eaffctl query-affordance: note: dropped " << ply->points.size() - raw.size()
                << " points without a finite position\n";
    }
  }
  if (static_cast<int>(raw.size()) < 16) {
    return absl::InvalidArgumentError(absl::StrCat(o.mesh_path, ": ", raw.size(),
                                                   " points with a finite position; the service needs at least 16"));
  }
  QueryCloud out;
  out.kind = "point cloud";
  for (auto& p : raw) p = Apply(to_query, p);
  const geometry::Aabb box = geometry::ComputeAabb(raw);
  WarnOfSize(o, box.Diagonal(), "cloud");
  if (static_cast<int>(raw.size()) > o.points) {
    auto sel = geometry::FarthestPointSample(raw, o.points);
    if (!sel.ok()) return sel.status();
    out.points = geometry::Gather(raw, *sel);
  } else {
    out.points = std::move(raw);
  }
  out.mask.assign(out.points.size(), 1);
  out.part_points = static_cast<int>(out.points.size());
  return out;
}

int RunQuery(const QueryOptions& o) {
  // ---- options
  auto task = ParseTaskName(o.task);
  if (!task.ok()) return Fail(kExitUsage, std::string(task.status().message()));
  if (o.points < 16 || o.points > kMaxPoints) {
    return Fail(kExitUsage, absl::StrCat("--points ", o.points, " is outside [16, ", kMaxPoints,
                                         "] (the service's limit per query)"));
  }
  if (o.oversample < 1 || o.oversample > 256) return Fail(kExitUsage, "--oversample must be in [1, 256]");
  auto frame = QueryFrameOf(o);
  if (!frame.ok()) return Fail(kExitUsage, std::string(frame.status().message()));
  const Eigen::Matrix4d to_query = *frame;
  const Eigen::Matrix4d to_mesh = to_query.inverse();

  // ---- input: a mesh (its surface sampled) or a point cloud (taken as it is)
  std::error_code ec;
  if (!fs::exists(o.mesh_path, ec)) return Fail(kExitFailure, absl::StrCat("input '", o.mesh_path, "' does not exist"));
  if (!fs::is_regular_file(o.mesh_path, ec)) return Fail(kExitFailure, absl::StrCat("input '", o.mesh_path, "' is not a file"));
  const double mb = static_cast<double>(fs::file_size(o.mesh_path, ec)) / (1 << 20);
  if (mb > o.max_mesh_mb) {
    return Fail(kExitFailure, absl::StrFormat("input '%s' is %.1f MiB, above --max-mesh-mb %.0f", o.mesh_path, mb,
                                              o.max_mesh_mb));
  }
  auto kind = InputKindOf(o.mesh_path);
  if (!kind.ok()) return Fail(kExitFailure, std::string(kind.status().message()));
  auto view = ParseView(o.view);
  if (!view.ok()) return Fail(kExitUsage, std::string(view.status().message()));
  QueryCloud input;
  absl::StatusOr<QueryCloud> loaded = (*kind == InputKind::kPcdCloud || *kind == InputKind::kPlyCloud)
                                          ? PointCloudInput(o, *kind, to_query, *view)
                                          : MeshInput(o, *kind, to_query, *view);
  if (!loaded.ok()) return Fail(kExitFailure, std::string(loaded.status().message()));
  input = std::move(*loaded);
  const geometry::Points& q_points = input.points;
  const std::vector<uint8_t>& mask = input.mask;
  const int n_part = input.part_points;
  const geometry::TriangleMesh& q_mesh = input.mesh;

  // ---- query
  auto channel = MakeClientChannel(o.client);
  if (!channel.ok()) return Fail(kExitUsage, std::string(channel.status().message()));
  auto stub = v1::Affordance::NewStub(*channel);
  grpc::ClientContext ctx;
  if (auto st = PrepareContext(o.client, &ctx); !st.ok()) return Fail(kExitUsage, std::string(st.message()));
  v1::QueryRequest req;
  req.set_task(*task);
  auto* pts = req.mutable_points();
  pts->add_shape(static_cast<int64_t>(q_points.size()));
  pts->add_shape(3);
  for (const auto& p : q_points) {
    pts->add_values(p.x());
    pts->add_values(p.y());
    pts->add_values(p.z());
  }
  if (!o.part.empty()) {
    for (uint8_t m : mask) req.add_target_mask(m ? 1.f : 0.f);
  }
  v1::QueryResponse resp;
  grpc::Status st = stub->Query(&ctx, req, &resp);
  if (!st.ok()) {
    return Fail(kExitFailure, absl::StrCat(o.client.address, ": ", st.error_message(), " (code ",
                                           static_cast<int>(st.error_code()), ")"));
  }
  if (resp.scores_size() != static_cast<int>(q_points.size())) {
    return Fail(kExitFailure, absl::StrCat("the server answered ", resp.scores_size(), " scores for ", q_points.size(),
                                           " points"));
  }
  std::vector<float> scores(resp.scores().begin(), resp.scores().end());
  geometry::Points mesh_points;
  for (const auto& p : q_points) mesh_points.push_back(Apply(to_mesh, p));

  // ---- outputs
  const std::string prefix =
      o.out_prefix.empty() ? (fs::path(o.mesh_path).stem().string() + "-affordance") : o.out_prefix;
  const std::string ply_path = o.ply_path.empty() ? prefix + ".ply" : o.ply_path;
  const std::string json_path = o.json_path.empty() ? prefix + ".json" : o.json_path;
  const std::string png_path = o.png_path.empty() ? prefix + ".png" : o.png_path;
  {
    geometry::PlyPointCloud ply;
    ply.points = mesh_points;
    geometry::PlyFloatProperty score{"score", scores};
    geometry::PlyUcharProperty part{"mask", mask};
    for (size_t i = 0; i < scores.size(); ++i) {
      const viz::Rgb c = mask[i] ? viz::Turbo(scores[i]) : viz::Rgb{200, 200, 200};
      ply.colors.push_back({c.r, c.g, c.b});
    }
    ply.float_properties.push_back(std::move(score));
    ply.uchar_properties.push_back(std::move(part));
    if (auto w = geometry::WritePlyFile(ply_path, ply, geometry::PlyFormat::kBinaryLittleEndian); !w.ok()) {
      return Fail(kExitFailure, std::string(w.message()));
    }
  }
  // Summary numbers (query frame for the words, mesh frame for coordinates).
  std::vector<int> order(scores.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b] || (scores[a] == scores[b] && a < b); });
  const int n_top = std::max(1, n_part / 20);
  Eigen::Vector3d top_q = Eigen::Vector3d::Zero(), top_m = Eigen::Vector3d::Zero();
  for (int k = 0; k < n_top; ++k) {
    top_q += q_points[order[k]].cast<double>();
    top_m += mesh_points[order[k]].cast<double>();
  }
  top_q /= n_top;
  top_m /= n_top;
  double mean = 0;
  for (size_t i = 0; i < scores.size(); ++i) mean += mask[i] ? scores[i] : 0.0;
  mean /= n_part;
  const float max_score = scores[order[0]];
  {
    nlohmann::json j;
    j["mesh"] = o.mesh_path;
    j["input"] = input.kind;  // "mesh" or "point cloud"
    j["view"] = o.view.empty() ? nlohmann::json(nullptr) : nlohmann::json(o.view);
    j["task"] = TaskLabel(resp.task());
    j["model_version"] = resp.model_version();
    j["num_points"] = q_points.size();
    j["part"] = o.part.empty() ? nlohmann::json(nullptr) : nlohmann::json(o.part);
    j["part_points"] = n_part;
    j["frame"] = "mesh";  // points in the mesh file's own coordinates
    j["units"] = o.units;
    j["scale"] = o.scale;
    j["up"] = o.up;
    j["front"] = o.front;
    std::vector<double> tq;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) tq.push_back(to_query(r, c));
    j["mesh_to_query"] = tq;
    nlohmann::json p = nlohmann::json::array();
    for (const auto& v : mesh_points) p.push_back({v.x(), v.y(), v.z()});
    j["points"] = p;
    j["scores"] = scores;
    j["target_mask"] = mask;
    j["summary"] = {{"max_score", max_score},
                    {"mean_score_on_part", mean},
                    {"top_points", n_top},
                    {"top_centroid", {top_m.x(), top_m.y(), top_m.z()}},
                    {"top_region", Whereabouts(geometry::ComputeAabb(q_points), top_q)}};
    std::ofstream out(json_path);
    out << j.dump() << "\n";
    if (!out) return Fail(kExitFailure, absl::StrCat("cannot write ", json_path));
  }
  {
    MapPictureOptions po;
    po.panel_px = o.panel_px;
    if (!q_mesh.triangles.empty() && q_mesh.triangles.size() <= 2'000'000) po.mesh = &q_mesh;
    po.title = absl::StrCat(fs::path(o.mesh_path).filename().string(), " ", TaskLabel(resp.task()), " CP V",
                            resp.model_version());
    auto img = RenderMapViews(q_points, scores, mask, po);
    if (!img.ok()) return Fail(kExitFailure, std::string(img.status().message()));
    if (auto w = viz::WritePng(png_path, *img); !w.ok()) return Fail(kExitFailure, std::string(w.message()));
  }
  std::cout << absl::StrFormat("%s (%s%s): %d points (%d on %s), task %s, model version %d\n", o.mesh_path, input.kind,
                               o.view.empty() ? "" : ", view " + o.view, q_points.size(), n_part,
                               o.part.empty() ? (input.kind == "mesh" ? "the whole mesh" : "the whole cloud")
                                              : "part '" + o.part + "'",
                               TaskLabel(resp.task()), resp.model_version());
  std::cout << absl::StrFormat("scores: max %.3f, mean on part %.3f; top %d points around (%.4g, %.4g, %.4g) [mesh "
                               "units], %s of the object\n",
                               max_score, mean, n_top, top_m.x(), top_m.y(), top_m.z(),
                               Whereabouts(geometry::ComputeAabb(q_points), top_q));
  std::cout << "wrote " << ply_path << ", " << json_path << ", " << png_path << "\n";
  return kExitOk;
}

}  // namespace

void RegisterQueryCommand(CLI::App& app, Action* action) {
  auto o = std::make_shared<QueryOptions>();
  CLI::App* q = app.add_subcommand("query-affordance",
                                   "Affordance map of a mesh or point cloud from a running server: PLY, JSON and PNG");
  q->add_option("MESH", o->mesh_path,
                "mesh (OBJ; STL, PLY with faces, glTF 2/GLB, COLLADA, FBX, 3MF, OFF, ... through assimp) or point "
                "cloud (PCD ascii/binary, PLY with vertices only)")
      ->required();
  q->add_option("--view", o->view,
                "meshes only: keep what is visible from 'front' (the training's three viewpoints) or from a camera "
                "at X,Y,Z (metres, query frame); default: the whole surface");
  AddClientOptions(q, &o->client);
  q->add_option("--task", o->task, "close_door, open_door, push_drawer or pull_drawer (default: the server's)");
  q->add_option("--points", o->points, "points sampled on the mesh and scored")->capture_default_str();
  q->add_option("--part", o->part, "target part: an OBJ group or object name (default: the whole mesh)");
  q->add_option("--units", o->units, "units of the mesh coordinates: m, cm, mm or in")->capture_default_str();
  q->add_option("--scale", o->scale, "extra scale factor applied after --units")->capture_default_str();
  q->add_option("--up", o->up, "mesh axis that points up (x, y, z, -x, -y, -z)")->capture_default_str();
  q->add_option("--front", o->front, "mesh axis the object's front faces")->capture_default_str();
  q->add_option("--transform", o->transform,
                "row-major 4x4 affine map applied last (metres, z up, front +x), 16 numbers");
  q->add_option("--oversample", o->oversample, "surface samples per point before FPS")->capture_default_str();
  q->add_option("--seed", o->seed, "sampling seed")->capture_default_str();
  q->add_option("--out", o->out_prefix, "output prefix: PREFIX.ply, PREFIX.json, PREFIX.png (default MESH-affordance)");
  q->add_option("--ply", o->ply_path, "PLY output path (overrides --out)");
  q->add_option("--json", o->json_path, "JSON output path (overrides --out)");
  q->add_option("--png", o->png_path, "PNG output path (overrides --out)");
  q->add_option("--panel-px", o->panel_px, "PNG view size in pixels")->check(CLI::Range(64, 2048))->capture_default_str();
  q->add_option("--max-mesh-mb", o->max_mesh_mb, "refuse larger OBJ files")->capture_default_str();
  q->add_option("--max-triangles", o->max_triangles, "refuse meshes with more triangles")->capture_default_str();
  q->callback([o, action] { *action = [o] { return RunQuery(*o); }; });
}

}  // namespace e2eaff::cli
