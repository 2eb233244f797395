// Canonical point clouds of task objects (method.md §4), built once per
// object from its asset and cached on disk.
//
// Build (BuildCanonicalCloud), with the parts in the closed state (q = 0):
//  1. sample `samples_per_part` (8192*32) points on the surface of each part
//     (area-weighted over the part's meshes; a part with boxes only is sampled
//     on its box meshes), body in the object frame, target moved there by
//     PartInObject(0);
//  2. FPS the union to `fps_points` (65,536);
//  3. keep the points visible (hidden-point removal, radius factor
//     `hpr_radius_factor`) from at least one of three viewpoints IN FRONT of
//     the object. The method's viewpoints [-D,0,D], [-D,+-D,D] (D = bounding-box
//     diagonal x `viewpoint_distance_factor`) are given for an object facing
//     -x; our objects face +x (task_object.h), so we mirror x and use
//     c + [D,0,D], c + [D,+D,D], c + [D,-D,D], with c the centre of the
//     object's closed-state bounding box;
//  4. FPS to `num_points` (8192);
//  5. express target points in the part frame (on_target = 1) and the others
//     in the object frame (on_target = 0).
// Deterministic for a given (asset, config). Errors: InvalidArgument for bad
// config or an object without surface; FailedPrecondition when fewer than
// num_points points are visible.
//
// Cache (GetCanonicalCloud): file `<cache_dir>/<id>-<key16>.e2cloud` where
// key = SHA-256(content_hash | target_link | cloud parameters). Binary layout
// (little-endian): "E2AFCLD1", u32 format version (1), u32 key length, key
// bytes, u64 point count N, u64 FNV-1a-64 checksum of the payload, payload =
// N x 3 float32 xyz then N uint8 mask. A file is used only if magic, version,
// key and checksum all match; otherwise the cloud is rebuilt and rewritten
// (write to a temporary file, then rename). Since the key contains the
// content hash of every asset file, a changed asset never hits an old cache
// entry. Thread-compatible; concurrent writers of one entry are safe (rename).
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "assets/task_object.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::assets {

struct CanonicalCloudConfig {
  int64_t samples_per_part = 8192 * 32;
  int64_t fps_points = 65536;
  int64_t num_points = 8192;
  double viewpoint_distance_factor = 1.0;
  double hpr_radius_factor = 100.0;
  uint64_t seed = 0;
  int num_threads = 1;  // FPS threads; does not change the result (not in the key)

  static absl::StatusOr<CanonicalCloudConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
  absl::Status Validate() const;
};

absl::StatusOr<geometry::LabeledCloud> BuildCanonicalCloud(const TaskObject& object,
                                                           const CanonicalCloudConfig& config = {});

// The three viewpoints of step 3, in the object frame.
std::vector<Eigen::Vector3d> CanonicalViewpoints(const TaskObject& object,
                                                 const CanonicalCloudConfig& config = {});

std::string CanonicalCloudKey(const TaskObject& object, const CanonicalCloudConfig& config);
std::string CanonicalCloudCachePath(const TaskObject& object, const CanonicalCloudConfig& config,
                                    const std::string& cache_dir);

struct CloudCacheStatus {
  bool hit = false;
  std::string path;
  std::string miss_reason;  // why the cache was not used (empty on a hit)
};

absl::StatusOr<geometry::LabeledCloud> GetCanonicalCloud(const TaskObject& object,
                                                         const CanonicalCloudConfig& config,
                                                         const std::string& cache_dir,
                                                         CloudCacheStatus* status = nullptr);

}  // namespace e2eaff::assets
