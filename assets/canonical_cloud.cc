#include "assets/canonical_cloud.h"

#include <unistd.h>

#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "assets/content_hash.h"
#include "geometry/fps.h"
#include "geometry/mesh.h"
#include "geometry/sampling.h"
#include "geometry/visibility.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
constexpr char kMagic[8] = {'E', '2', 'A', 'F', 'C', 'L', 'D', '1'};
constexpr uint32_t kFormatVersion = 1;

geometry::TriangleMesh PartSurface(const PartGeometry& g, const Eigen::Isometry3d& frame_in_object) {
  geometry::TriangleMesh out;
  for (const PartMesh& m : g.meshes) {
    geometry::TriangleMesh t;
    t.vertices = m.vertices;
    t.triangles = m.triangles;
    geometry::AppendMesh(geometry::TransformMesh(t, frame_in_object), &out);
  }
  if (g.meshes.empty()) {
    for (const CollisionBox& b : g.boxes) {
      geometry::AppendMesh(geometry::MakeBoxMesh(b.half_extents_m, frame_in_object * b.box_in_frame), &out);
    }
  }
  return out;
}

template <typename T>
void Put(std::string* s, const T& v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

}  // namespace

nlohmann::json CanonicalCloudConfig::ToJson() const {
  return {{"samples_per_part", samples_per_part},
          {"fps_points", fps_points},
          {"num_points", num_points},
          {"viewpoint_distance_factor", viewpoint_distance_factor},
          {"hpr_radius_factor", hpr_radius_factor},
          {"seed", seed},
          {"num_threads", num_threads}};
}

absl::Status CanonicalCloudConfig::Validate() const {
  if (samples_per_part < 1 || samples_per_part > (int64_t{1} << 26)) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: samples_per_part must be in [1, 2^26]");
  }
  if (fps_points < 1 || fps_points > 2 * samples_per_part) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: fps_points must be in [1, 2 * samples_per_part]");
  }
  if (num_points < 1 || num_points > fps_points) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: num_points must be in [1, fps_points]");
  }
  if (!(viewpoint_distance_factor > 0 && viewpoint_distance_factor < 1e3)) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: viewpoint_distance_factor must be in (0, 1000)");
  }
  if (!(hpr_radius_factor > 1 && hpr_radius_factor < 1e9)) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: hpr_radius_factor must be in (1, 1e9)");
  }
  if (num_threads < 1 || num_threads > 256) {
    return absl::InvalidArgumentError("CanonicalCloudConfig: num_threads must be in [1, 256]");
  }
  return absl::OkStatus();
}

absl::StatusOr<CanonicalCloudConfig> CanonicalCloudConfig::FromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("CanonicalCloudConfig: expected a JSON object");
  CanonicalCloudConfig c;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    auto need_int = [&]() -> absl::Status {
      if (!it->is_number_integer()) return absl::InvalidArgumentError(absl::StrCat("CanonicalCloudConfig: '", k, "' must be an integer"));
      return absl::OkStatus();
    };
    auto need_num = [&]() -> absl::Status {
      if (!it->is_number()) return absl::InvalidArgumentError(absl::StrCat("CanonicalCloudConfig: '", k, "' must be a number"));
      return absl::OkStatus();
    };
    absl::Status s;
    if (k == "samples_per_part") { if ((s = need_int()).ok()) c.samples_per_part = it->get<int64_t>(); }
    else if (k == "fps_points") { if ((s = need_int()).ok()) c.fps_points = it->get<int64_t>(); }
    else if (k == "num_points") { if ((s = need_int()).ok()) c.num_points = it->get<int64_t>(); }
    else if (k == "viewpoint_distance_factor") { if ((s = need_num()).ok()) c.viewpoint_distance_factor = it->get<double>(); }
    else if (k == "hpr_radius_factor") { if ((s = need_num()).ok()) c.hpr_radius_factor = it->get<double>(); }
    else if (k == "seed") {
      if (!it->is_number_unsigned()) s = absl::InvalidArgumentError("CanonicalCloudConfig: 'seed' must be a non-negative integer");
      else c.seed = it->get<uint64_t>();
    }
    else if (k == "num_threads") { if ((s = need_int()).ok()) c.num_threads = it->get<int>(); }
    else s = absl::InvalidArgumentError(absl::StrCat("CanonicalCloudConfig: unknown key '", k, "'"));
    if (!s.ok()) return s;
  }
  if (absl::Status s = c.Validate(); !s.ok()) return s;
  return c;
}

std::vector<Eigen::Vector3d> CanonicalViewpoints(const TaskObject& object, const CanonicalCloudConfig& config) {
  const Eigen::Vector3d c = 0.5 * (object.bounds_min_in_object + object.bounds_max_in_object);
  const double d = config.viewpoint_distance_factor * (object.bounds_max_in_object - object.bounds_min_in_object).norm();
  return {c + Eigen::Vector3d(d, 0, d), c + Eigen::Vector3d(d, d, d), c + Eigen::Vector3d(d, -d, d)};
}

absl::StatusOr<geometry::LabeledCloud> BuildCanonicalCloud(const TaskObject& object,
                                                           const CanonicalCloudConfig& config) {
  if (absl::Status s = config.Validate(); !s.ok()) return s;
  const Eigen::Isometry3d part_in_object = object.PartInObject(0.0);
  const geometry::TriangleMesh body = PartSurface(object.body, Eigen::Isometry3d::Identity());
  const geometry::TriangleMesh target = PartSurface(object.target, part_in_object);
  geometry::Points pts;
  std::vector<uint8_t> label;
  uint64_t seed = config.seed;
  for (int part = 0; part < 2; ++part) {
    const geometry::TriangleMesh& m = part == 0 ? body : target;
    if (m.triangles.empty() || geometry::SurfaceArea(m) <= 0) {
      if (part == 1) {
        return absl::InvalidArgumentError(absl::StrCat("object '", object.id, "': target part has no surface"));
      }
      continue;
    }
    absl::StatusOr<geometry::SurfaceSamples> s =
        geometry::SampleSurface(m, config.samples_per_part, seed * 2 + static_cast<uint64_t>(part) + 1);
    if (!s.ok()) {
      return absl::Status(s.status().code(), absl::StrCat("object '", object.id, "' ", part == 0 ? "body" : "target",
                                                          " sampling: ", s.status().message()));
    }
    pts.insert(pts.end(), s->points.begin(), s->points.end());
    label.insert(label.end(), s->points.size(), static_cast<uint8_t>(part));
  }
  geometry::FpsOptions fo;
  fo.num_threads = config.num_threads;
  const int64_t k1 = std::min<int64_t>(config.fps_points, static_cast<int64_t>(pts.size()));
  absl::StatusOr<std::vector<int32_t>> idx = geometry::FarthestPointSample(pts, k1, fo);
  if (!idx.ok()) return idx.status();
  geometry::Points p1 = geometry::Gather(pts, *idx);
  std::vector<uint8_t> l1 = geometry::Gather(label, *idx);
  geometry::HprOptions ho;
  ho.radius_factor = config.hpr_radius_factor;
  absl::StatusOr<std::vector<int32_t>> vis = geometry::VisiblePointIndicesUnion(p1, CanonicalViewpoints(object, config), ho);
  if (!vis.ok()) return vis.status();
  if (static_cast<int64_t>(vis->size()) < config.num_points) {
    return absl::FailedPreconditionError(absl::StrCat("object '", object.id, "': only ", vis->size(),
                                                      " points visible, fewer than num_points=", config.num_points));
  }
  geometry::Points p2 = geometry::Gather(p1, *vis);
  std::vector<uint8_t> l2 = geometry::Gather(l1, *vis);
  absl::StatusOr<std::vector<int32_t>> idx2 = geometry::FarthestPointSample(p2, config.num_points, fo);
  if (!idx2.ok()) return idx2.status();
  geometry::LabeledCloud out;
  out.points = geometry::Gather(p2, *idx2);
  out.on_target = geometry::Gather(l2, *idx2);
  const Eigen::Isometry3f object_in_part = part_in_object.inverse().cast<float>();
  for (size_t i = 0; i < out.points.size(); ++i) {
    if (out.on_target[i]) out.points[i] = object_in_part * out.points[i];
  }
  return out;
}

std::string CanonicalCloudKey(const TaskObject& object, const CanonicalCloudConfig& config) {
  nlohmann::json params = config.ToJson();
  params.erase("num_threads");
  return Sha256Hex(absl::StrCat("e2eaff canonical cloud v", kFormatVersion, "|", object.content_hash, "|",
                                object.target_link, "|", params.dump()));
}

std::string CanonicalCloudCachePath(const TaskObject& object, const CanonicalCloudConfig& config,
                                    const std::string& cache_dir) {
  std::string safe = object.id;
  for (char& c : safe) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) c = '_';
  }
  return absl::StrCat(cache_dir, "/", safe, "-", CanonicalCloudKey(object, config).substr(0, 16), ".e2cloud");
}

namespace {

absl::StatusOr<geometry::LabeledCloud> ReadCache(const std::string& path, const std::string& key) {
  absl::StatusOr<std::string> bytes = ReadFileToString(path);
  if (!bytes.ok()) return absl::NotFoundError("no cache file");
  const std::string& b = *bytes;
  size_t off = 0;
  auto take = [&](void* dst, size_t n) {
    if (off + n > b.size()) return false;
    std::memcpy(dst, b.data() + off, n);
    off += n;
    return true;
  };
  char magic[8];
  uint32_t version = 0, key_len = 0;
  if (!take(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) return absl::DataLossError("bad magic");
  if (!take(&version, 4) || version != kFormatVersion) return absl::DataLossError("format version mismatch");
  if (!take(&key_len, 4) || key_len != key.size() || off + key_len > b.size()) return absl::DataLossError("key mismatch");
  if (b.compare(off, key_len, key) != 0) return absl::DataLossError("key mismatch (asset or parameters changed)");
  off += key_len;
  uint64_t n = 0, checksum = 0;
  if (!take(&n, 8) || !take(&checksum, 8)) return absl::DataLossError("truncated header");
  if (n > (uint64_t{1} << 28) || b.size() - off != n * 13) return absl::DataLossError("payload size mismatch");
  if (Fnv1a64(b.data() + off, n * 13) != checksum) return absl::DataLossError("checksum mismatch");
  geometry::LabeledCloud c;
  c.points.resize(n);
  c.on_target.resize(n);
  for (uint64_t i = 0; i < n; ++i) {
    float xyz[3];
    take(xyz, 12);
    c.points[i] = Eigen::Vector3f(xyz[0], xyz[1], xyz[2]);
  }
  take(c.on_target.data(), n);
  return c;
}

absl::Status WriteCache(const std::string& path, const std::string& key, const geometry::LabeledCloud& c) {
  std::string payload;
  payload.reserve(c.points.size() * 13);
  for (const Eigen::Vector3f& p : c.points) {
    Put(&payload, p.x());
    Put(&payload, p.y());
    Put(&payload, p.z());
  }
  payload.append(reinterpret_cast<const char*>(c.on_target.data()), c.on_target.size());
  std::string out(kMagic, 8);
  Put(&out, kFormatVersion);
  Put(&out, static_cast<uint32_t>(key.size()));
  out += key;
  Put(&out, static_cast<uint64_t>(c.points.size()));
  Put(&out, Fnv1a64(payload.data(), payload.size()));
  out += payload;
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create cache directory for '", path, "': ", ec.message()));
  const std::string tmp = absl::StrCat(path, ".tmp.", ::getpid());
  if (absl::Status s = WriteStringToFile(tmp, out); !s.ok()) return s;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    return absl::InternalError(absl::StrCat("cannot rename cache file to '", path, "'"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<geometry::LabeledCloud> GetCanonicalCloud(const TaskObject& object, const CanonicalCloudConfig& config,
                                                         const std::string& cache_dir, CloudCacheStatus* status) {
  if (absl::Status s = config.Validate(); !s.ok()) return s;
  const std::string key = CanonicalCloudKey(object, config);
  const std::string path = CanonicalCloudCachePath(object, config, cache_dir);
  CloudCacheStatus st;
  st.path = path;
  absl::StatusOr<geometry::LabeledCloud> cached = ReadCache(path, key);
  if (cached.ok() && static_cast<int64_t>(cached->points.size()) == config.num_points) {
    st.hit = true;
    if (status) *status = st;
    return cached;
  }
  st.miss_reason = cached.ok() ? "point count mismatch" : std::string(cached.status().message());
  absl::StatusOr<geometry::LabeledCloud> built = BuildCanonicalCloud(object, config);
  if (!built.ok()) return built.status();
  if (absl::Status s = WriteCache(path, key, *built); !s.ok()) return s;
  if (status) *status = st;
  return built;
}

}  // namespace e2eaff::assets
