#include "assets/task_object.h"

namespace e2eaff::assets {

Eigen::Isometry3d TaskObject::PartInObject(double q) const {
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  if (joint_kind == JointKind::kRevolute) {
    motion.linear() = Eigen::AngleAxisd(q, joint_axis.normalized()).toRotationMatrix();
  } else {
    motion.translation() = q * joint_axis.normalized();
  }
  return joint_in_object * motion;
}

}  // namespace e2eaff::assets
