#include "geometry/transform.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {

absl::StatusOr<Eigen::Quaterniond> QuaternionFromWxyz(double w, double x, double y, double z) {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  if (!std::isfinite(n) || n < 1e-12) {
    return absl::InvalidArgumentError(
        absl::StrCat("quaternion (w,x,y,z) = (", w, ", ", x, ", ", y, ", ", z,
                     ") is zero or not finite"));
  }
  return Eigen::Quaterniond(w / n, x / n, y / n, z / n);
}

absl::StatusOr<Eigen::Quaterniond> QuaternionFromWxyz(const std::array<double, 4>& q) {
  return QuaternionFromWxyz(q[0], q[1], q[2], q[3]);
}

std::array<double, 4> QuaternionToWxyz(const Eigen::Quaterniond& q) {
  const double s = q.w() < 0 ? -1.0 : 1.0;
  return {s * q.w(), s * q.x(), s * q.y(), s * q.z()};
}

Eigen::Isometry3d MakeIsometry(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = t;
  return pose;
}

Eigen::Isometry3d MakeIsometry(const Eigen::Vector3d& t, const Eigen::Matrix3d& r) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r;
  pose.translation() = t;
  return pose;
}

absl::StatusOr<Eigen::Isometry3d> IsometryFromPosWxyz(const std::array<double, 7>& v) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(v[i])) {
      return absl::InvalidArgumentError(absl::StrCat("pose position[", i, "] is not finite"));
    }
  }
  absl::StatusOr<Eigen::Quaterniond> q = QuaternionFromWxyz(v[3], v[4], v[5], v[6]);
  if (!q.ok()) return q.status();
  return MakeIsometry(Eigen::Vector3d(v[0], v[1], v[2]), *q);
}

std::array<double, 7> IsometryToPosWxyz(const Eigen::Isometry3d& pose) {
  const Eigen::Quaterniond q(pose.rotation());
  const auto wxyz = QuaternionToWxyz(q.normalized());
  const Eigen::Vector3d t = pose.translation();
  return {t.x(), t.y(), t.z(), wxyz[0], wxyz[1], wxyz[2], wxyz[3]};
}

Eigen::Isometry3d RotationAbout(const Eigen::Vector3d& axis, double angle_rad) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  return pose;
}

Eigen::Isometry3d Translation(const Eigen::Vector3d& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = t;
  return pose;
}

double RotationDistanceRad(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::Matrix3d r = a.rotation().transpose() * b.rotation();
  const double c = std::clamp((r.trace() - 1.0) * 0.5, -1.0, 1.0);
  return std::acos(c);
}

double TranslationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

Eigen::Vector3f TransformPoint(const Eigen::Isometry3d& pose, const Eigen::Vector3f& p) {
  return (pose * p.cast<double>()).cast<float>();
}

Points TransformPoints(const Eigen::Isometry3d& pose, const Points& points) {
  Points out = points;
  TransformPointsInPlace(pose, &out);
  return out;
}

void TransformPointsInPlace(const Eigen::Isometry3d& pose, Points* points) {
  const Eigen::Matrix3f r = pose.linear().cast<float>();
  const Eigen::Vector3f t = pose.translation().cast<float>();
  for (auto& p : *points) p = r * p + t;
}

void PoseLabeledCloud(const LabeledCloud& cloud, const Eigen::Isometry3d& object_in_world,
                      const Eigen::Isometry3d& part_in_world, Points* out) {
  const Eigen::Matrix3f ro = object_in_world.linear().cast<float>();
  const Eigen::Vector3f to = object_in_world.translation().cast<float>();
  const Eigen::Matrix3f rp = part_in_world.linear().cast<float>();
  const Eigen::Vector3f tp = part_in_world.translation().cast<float>();
  out->resize(cloud.points.size());
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const bool on = i < cloud.on_target.size() && cloud.on_target[i] != 0;
    (*out)[i] = on ? Eigen::Vector3f(rp * cloud.points[i] + tp)
                   : Eigen::Vector3f(ro * cloud.points[i] + to);
  }
}

}  // namespace e2eaff::geometry
