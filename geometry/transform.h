// Rigid transforms: Eigen::Isometry3d helpers, quaternion (w, x, y, z) order
// conversions, moving Points and labelled clouds.
//
// Conventions: a pose `a_in_b` maps coordinates in frame a to frame b
// (p_b = a_in_b * p_a). Quaternions are given and returned in (w, x, y, z)
// order (Eigen's constructor order, NOT its coeffs() storage order x,y,z,w).
// Poses as 7 numbers are [x, y, z, qw, qx, qy, qz] (metres). Input
// quaternions are normalised; a zero or non-finite quaternion is an error.
// Pure functions, thread-compatible.
#pragma once

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

absl::StatusOr<Eigen::Quaterniond> QuaternionFromWxyz(double w, double x, double y, double z);
absl::StatusOr<Eigen::Quaterniond> QuaternionFromWxyz(const std::array<double, 4>& wxyz);
// Returned with w >= 0 (q and -q are the same rotation).
std::array<double, 4> QuaternionToWxyz(const Eigen::Quaterniond& q);

Eigen::Isometry3d MakeIsometry(const Eigen::Vector3d& translation, const Eigen::Quaterniond& rotation);
Eigen::Isometry3d MakeIsometry(const Eigen::Vector3d& translation, const Eigen::Matrix3d& rotation);
absl::StatusOr<Eigen::Isometry3d> IsometryFromPosWxyz(const std::array<double, 7>& pos_wxyz);
std::array<double, 7> IsometryToPosWxyz(const Eigen::Isometry3d& pose);

// Rotation about a unit axis (normalised here) by angle_rad.
Eigen::Isometry3d RotationAbout(const Eigen::Vector3d& axis, double angle_rad);
Eigen::Isometry3d Translation(const Eigen::Vector3d& t);

// Angle (rad, in [0, pi]) of the relative rotation, and translation distance.
double RotationDistanceRad(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);
double TranslationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

Eigen::Vector3f TransformPoint(const Eigen::Isometry3d& pose, const Eigen::Vector3f& p);
Points TransformPoints(const Eigen::Isometry3d& pose, const Points& points);
void TransformPointsInPlace(const Eigen::Isometry3d& pose, Points* points);

// The run-time step of method.md §4: points with on_target == 1 are mapped by
// part_in_world, the others by object_in_world. `out` is resized.
void PoseLabeledCloud(const LabeledCloud& cloud, const Eigen::Isometry3d& object_in_world,
                      const Eigen::Isometry3d& part_in_world, Points* out);

}  // namespace e2eaff::geometry
