#include "learner/observation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "geometry/fps.h"

namespace e2eaff::learner {
namespace {

Eigen::Isometry3f ToIso(const Pose& p) {
  Eigen::Isometry3f t = Eigen::Isometry3f::Identity();
  t.linear() = p.orientation.normalized().toRotationMatrix();
  t.translation() = p.position;
  return t;
}

float Clip(float v, float c) { return std::min(c, std::max(-c, v)); }

// World positions of the object points and MP from them.
Eigen::Vector3f ComputeMp(const ObservationConfig& config, const PreparedObject& obj, const std::vector<float>& map,
                          const std::vector<Eigen::Vector3f>& world) {
  const size_t n = obj.points.size();
  float mx = -std::numeric_limits<float>::max();
  for (size_t i = 0; i < n; ++i) mx = std::max(mx, map[i] * obj.mask_f[i]);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int cnt = 0;
  for (size_t i = 0; i < n; ++i)
    if (map[i] * obj.mask_f[i] >= mx - config.mp_window) {
      sum += world[i].cast<double>();
      ++cnt;
    }
  return cnt > 0 ? Eigen::Vector3f((sum / cnt).cast<float>()) : Eigen::Vector3f::Zero();
}

void ObjectWorld(const PreparedObject& obj, const EnvState& env, std::vector<Eigen::Vector3f>* world) {
  const Eigen::Isometry3f to = ToIso(env.object), tp = ToIso(env.part);
  world->resize(obj.points.size());
  for (size_t i = 0; i < obj.points.size(); ++i) (*world)[i] = (obj.on_target[i] ? tp : to) * obj.points[i];
}

bool Finite(const Eigen::Vector3f& v) { return v.allFinite(); }

}  // namespace

std::vector<int32_t> FarthestPointIndices(const geometry::Points& pts, int k) {
  k = std::min<int>(k, static_cast<int>(pts.size()));
  if (k <= 0) return {};
  auto r = geometry::FarthestPointSample(pts, k);  // exact, start 0, ties -> lowest index
  return r.ok() ? *r : std::vector<int32_t>();
}

absl::StatusOr<PreparedObject> PrepareObject(const geometry::LabeledCloud& cloud,
                                             const Eigen::Isometry3f& part_in_object_closed, int object_points) {
  if (cloud.points.size() != cloud.on_target.size())
    return absl::InvalidArgumentError(absl::StrCat("cloud: points (", cloud.points.size(), ") and on_target (",
                                                   cloud.on_target.size(), ") differ in size"));
  if (static_cast<int>(cloud.points.size()) < object_points)
    return absl::InvalidArgumentError(absl::StrCat("cloud: has ", cloud.points.size(),
                                                   " points, observation.object_points needs at least ",
                                                   object_points));
  for (size_t i = 0; i < cloud.points.size(); ++i)
    if (!Finite(cloud.points[i])) return absl::InvalidArgumentError(absl::StrCat("cloud.points[", i, "]: not finite"));
  std::vector<int32_t> idx = FarthestPointIndices(cloud.points, object_points);
  if (static_cast<int>(idx.size()) != object_points)
    return absl::InvalidArgumentError("cloud: farthest point sampling failed");
  PreparedObject p;
  for (int32_t i : idx) {
    p.points.push_back(cloud.points[i]);
    p.on_target.push_back(cloud.on_target[i] ? 1 : 0);
    p.mask_f.push_back(cloud.on_target[i] ? 1.f : 0.f);
    p.closed_in_object.push_back(cloud.on_target[i] ? Eigen::Vector3f(part_in_object_closed * cloud.points[i])
                                                    : cloud.points[i]);
  }
  return p;
}

Eigen::Vector3f MaxPoint(const ObservationConfig& config, const PreparedObject& object, const std::vector<float>& map,
                         const EnvState& env) {
  std::vector<Eigen::Vector3f> world;
  ObjectWorld(object, env, &world);
  return ComputeMp(config, object, map, world);
}

Eigen::Vector3f AssembleObservation(const ObservationConfig& config, const PreparedObject& obj,
                                    const std::vector<float>& map, const geometry::Points& finger1,
                                    const geometry::Points& finger2, const EnvState& env,
                                    const ObservationSwitches& sw, float* cloud, float* state) {
  const float c = config.clip;
  std::vector<Eigen::Vector3f> world;
  ObjectWorld(obj, env, &world);
  const Eigen::Vector3f root = env.root_position;
  const size_t n = obj.points.size();
  float* o = cloud;
  for (size_t i = 0; i < n; ++i, o += 6) {
    const Eigen::Vector3f x = world[i] - root;
    o[0] = Clip(x.x(), c); o[1] = Clip(x.y(), c); o[2] = Clip(x.z(), c);
    o[3] = obj.mask_f[i];
    o[4] = sw.affordance_channel ? Clip(map[i] * obj.mask_f[i], c) : 0.f;
    o[5] = 0.f;
  }
  const geometry::Points* fingers[2] = {&finger1, &finger2};
  const Pose* fposes[2] = {&env.finger1, &env.finger2};
  for (int f = 0; f < 2; ++f) {
    const Eigen::Isometry3f t = ToIso(*fposes[f]);
    for (const auto& p : *fingers[f]) {
      const Eigen::Vector3f x = t * p - root;
      o[0] = Clip(x.x(), c); o[1] = Clip(x.y(), c); o[2] = Clip(x.z(), c);
      o[3] = 0.f; o[4] = 0.f; o[5] = 1.f;
      o += 6;
    }
  }
  const Eigen::Vector3f mp = ComputeMp(config, obj, map, world);
  for (int d = 0; d < config.sim_state_dims; ++d) state[d] = Clip(env.state[d], c);
  if (!config.previous_actions)
    for (int d = kPreviousActionFirstDim; d < kPreviousActionFirstDim + kPreviousActionDims; ++d) state[d] = 0.f;
  const Eigen::Vector3f a = root - mp, b = mp - env.hand_tip;
  for (int d = 0; d < 3; ++d) {
    state[43 + d] = sw.mpo ? Clip(a[d], c) : 0.f;
    state[46 + d] = sw.mpo ? Clip(b[d], c) : 0.f;
  }
  if (sw.num_tasks > 0)
    for (int t = 0; t < sw.num_tasks; ++t) state[config.state_dim + t] = (t == sw.task_index) ? 1.f : 0.f;
  if (sw.progress_dim >= 0 && config.episode_progress_steps > 0) {
    const float p = static_cast<float>(env.episode_step) / static_cast<float>(config.episode_progress_steps);
    state[sw.progress_dim] = std::clamp(p, 0.f, 1.f);
  }
  return mp;
}

float MaxPointReward(const RewardConfig& config, const Eigen::Vector3f& hand_tip, const Eigen::Vector3f& mp) {
  const float d = (hand_tip - mp).norm();
  float dist = 1.f / (1.f + d * d);
  dist *= dist;
  if (d <= config.mpr_threshold) dist *= 2.f;
  return config.mpr_coef * dist;
}

absl::Status ValidateEnvState(const EnvState& env, const std::string& where) {
  const Pose* poses[4] = {&env.object, &env.part, &env.finger1, &env.finger2};
  const char* names[4] = {"object", "part", "finger1", "finger2"};
  for (int i = 0; i < 4; ++i) {
    if (!Finite(poses[i]->position) || !poses[i]->orientation.coeffs().allFinite())
      return absl::InvalidArgumentError(absl::StrCat(where, ".", names[i], ": pose is not finite"));
    if (poses[i]->orientation.norm() < 1e-6f)
      return absl::InvalidArgumentError(absl::StrCat(where, ".", names[i], ": quaternion has zero norm"));
  }
  if (!Finite(env.root_position)) return absl::InvalidArgumentError(absl::StrCat(where, ".root_position: not finite"));
  if (!Finite(env.hand_tip)) return absl::InvalidArgumentError(absl::StrCat(where, ".hand_tip: not finite"));
  for (size_t d = 0; d < env.state.size(); ++d)
    if (!std::isfinite(env.state[d]))
      return absl::InvalidArgumentError(absl::StrCat(where, ".state[", d, "]: not finite"));
  return absl::OkStatus();
}

}  // namespace e2eaff::learner
