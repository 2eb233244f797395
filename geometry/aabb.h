// Axis-aligned bounding boxes.
//
// Contract: an Aabb is either empty (IsEmpty(): min > max on some axis, the
// state after default construction) or min <= max component-wise. Units are
// those of the points (metres in this project); the box lives in the frame of
// the points it was built from. Plain value type; no threading concerns.
#pragma once

#include <limits>

#include <Eigen/Core>

#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

struct Aabb {
  // Default: empty (min = +inf, max = -inf).
  Eigen::Vector3d min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());

  bool IsEmpty() const { return (min.array() > max.array()).any(); }
  void Extend(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void Extend(const Aabb& other) {
    if (other.IsEmpty()) return;
    Extend(other.min);
    Extend(other.max);
  }
  // Zero for an empty box.
  Eigen::Vector3d Center() const { return IsEmpty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0.5 * (min + max)); }
  Eigen::Vector3d Size() const { return IsEmpty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(max - min); }
  double Diagonal() const { return Size().norm(); }
  // Inclusive, with an optional tolerance grown on every side.
  bool Contains(const Eigen::Vector3d& p, double tolerance = 0.0) const {
    return !IsEmpty() && (p.array() >= min.array() - tolerance).all() &&
           (p.array() <= max.array() + tolerance).all();
  }
};

// Box of a point set; empty for no points.
Aabb ComputeAabb(const Points& points);

}  // namespace e2eaff::geometry
