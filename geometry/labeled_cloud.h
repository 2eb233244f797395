// A point cloud whose points are labelled as on / off an object's target part.
//
// Contract: `points.size() == on_target.size()`. Points with on_target == 1
// are expressed in the target part's frame; the others in the object frame
// (method.md §4). Units: metres. This is the canonical cloud that assets/
// builds once per task object and that learner/ and server/ move with poses.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace e2eaff::geometry {

using Points = std::vector<Eigen::Vector3f>;

struct LabeledCloud {
  Points points;
  std::vector<uint8_t> on_target;  // 1 = target-part point, 0 = fixed point.
};

}  // namespace e2eaff::geometry
