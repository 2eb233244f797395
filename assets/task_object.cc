#include "assets/task_object.h"

#include <algorithm>
#include <cctype>
#include <cmath>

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
  const PartMesh* bar = nullptr;
  for (const PartMesh& m : t.target.meshes) {
    std::string name = m.name;
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
    if (name.find("handle") == std::string::npos) continue;
    if (name.find("knob") != std::string::npos) return "knob";
    if (bar == nullptr && name.find("bar") != std::string::npos) bar = &m;
  }
  if (bar == nullptr) return "other";
  // The bar's long axis in the object frame with the part closed (z up, y
  // across the front face); part frames follow the asset's convention
  // (PartNet's are y up).
  const Eigen::Matrix3d part_in_object = t.PartInObject(0.0).linear();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (const Eigen::Vector3d& v : bar->vertices) {
    const Eigen::Vector3d v_in_object = part_in_object * v;
    lo = lo.cwiseMin(v_in_object), hi = hi.cwiseMax(v_in_object);
  }
  const Eigen::Vector3d extent_m = hi - lo;
  if (bar->vertices.empty() || std::abs(extent_m.z() - extent_m.y()) < 1e-6) return "bar";
  return extent_m.z() > extent_m.y() ? "vertical_bar" : "horizontal_bar";
}

}  // namespace e2eaff::assets
