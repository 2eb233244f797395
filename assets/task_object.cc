#include "assets/task_object.h"

#include <algorithm>
#include <cctype>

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

std::string HandleKindOf(const TaskObject& t) {
  if (!t.has_handle) return "none";
  bool bar = false;
  for (const PartMesh& m : t.target.meshes) {
    std::string name = m.name;
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
    if (name.find("handle") == std::string::npos) continue;
    if (name.find("knob") != std::string::npos) return "knob";
    bar = bar || name.find("bar") != std::string::npos;
  }
  return bar ? "bar" : "other";
}

}  // namespace e2eaff::assets
