#include "assets/robot_model.h"

#include <cmath>
#include <limits>
#include <sstream>

namespace e2eaff::assets {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d CylinderInertia(double m, double r, const Eigen::Vector3d& a,
                                const Eigen::Vector3d& b) {
  Eigen::Vector3d d = b - a;
  const double len = d.norm();
  if (len < 1e-9) {
    return Eigen::Matrix3d::Identity() * (0.4 * m * r * r);
  }
  d /= len;
  const Eigen::Matrix3d ddt = d * d.transpose();
  return m * (3 * r * r + len * len) / 12.0 * (Eigen::Matrix3d::Identity() - ddt) +
         0.5 * m * r * r * ddt;
}

Eigen::Matrix3d BoxInertia(double m, const Eigen::Vector3d& size) {
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  inertia(0, 0) = m / 12.0 * (size.y() * size.y() + size.z() * size.z());
  inertia(1, 1) = m / 12.0 * (size.x() * size.x() + size.z() * size.z());
  inertia(2, 2) = m / 12.0 * (size.x() * size.x() + size.y() * size.y());
  return inertia;
}

RobotLink CapsuleLink(const std::string& name, double mass, Eigen::Vector3d a,
                      Eigen::Vector3d b, double r) {
  RobotLink link;
  link.name = name;
  link.mass_kg = mass;
  link.com = 0.5 * (a + b);
  link.inertia_com = CylinderInertia(mass, r, a, b);
  link.capsules.push_back({a, b, r});
  return link;
}

// Deterministic surface sample of an axis-aligned box: a 2 mm grid on every
// face, then farthest-point sampling to n points starting at the point
// nearest the centre of the inner pad face.
std::vector<Eigen::Vector3d> SampleBoxSurface(const Eigen::Vector3d& lo,
                                              const Eigen::Vector3d& hi,
                                              const Eigen::Vector3d& seed_point,
                                              int n) {
  std::vector<Eigen::Vector3d> cand;
  const double step = 0.002;
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const int nu = std::max(1, static_cast<int>(std::round((hi[u] - lo[u]) / step)));
    const int nv = std::max(1, static_cast<int>(std::round((hi[v] - lo[v]) / step)));
    for (int side = 0; side < 2; ++side) {
      for (int i = 0; i <= nu; ++i) {
        for (int j = 0; j <= nv; ++j) {
          Eigen::Vector3d p;
          p[axis] = side == 0 ? lo[axis] : hi[axis];
          p[u] = lo[u] + (hi[u] - lo[u]) * i / nu;
          p[v] = lo[v] + (hi[v] - lo[v]) * j / nv;
          cand.push_back(p);
        }
      }
    }
  }
  std::vector<double> dist(cand.size(), std::numeric_limits<double>::infinity());
  size_t cur = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < cand.size(); ++i) {
    const double d = (cand[i] - seed_point).squaredNorm();
    if (d < best) best = d, cur = i;
  }
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < n; ++k) {
    out.push_back(cand[cur]);
    size_t next = 0;
    double far = -1;
    for (size_t i = 0; i < cand.size(); ++i) {
      dist[i] = std::min(dist[i], (cand[i] - cand[cur]).squaredNorm());
      if (dist[i] > far) far = dist[i], next = i;
    }
    cur = next;
  }
  return out;
}

RobotJoint Joint(const std::string& name, RobotJointType type, const std::string& parent,
                 const std::string& child, Eigen::Vector3d xyz, Eigen::Vector3d rpy,
                 Eigen::Vector3d axis, double lo, double hi, double effort, double vel,
                 double armature) {
  RobotJoint j;
  j.name = name;
  j.type = type;
  j.parent = parent;
  j.child = child;
  j.origin_xyz = xyz;
  j.origin_rpy = rpy;
  j.axis = axis;
  j.lower = lo;
  j.upper = hi;
  j.effort = effort;
  j.velocity = vel;
  j.armature = armature;
  return j;
}

}  // namespace

const RobotLink* RobotModel::FindLink(const std::string& name) const {
  for (const auto& l : links) {
    if (l.name == name) return &l;
  }
  return nullptr;
}

const RobotJoint* RobotModel::FindJoint(const std::string& name) const {
  for (const auto& j : joints) {
    if (j.name == name) return &j;
  }
  return nullptr;
}

std::array<double, 11> RobotModel::DefaultPose() const {
  std::array<double, 11> pose{};
  for (int i = 0; i < 11; ++i) {
    const RobotJoint* j = FindJoint(actuated_joints[i]);
    if (j == nullptr) continue;
    pose[i] = i < 9 ? 0.3 * (j->lower + j->upper) : j->upper;
  }
  return pose;
}

RobotModel MakePandaModel(const PandaOptions& o) {
  using V = Eigen::Vector3d;
  using T = RobotJointType;
  RobotModel m;
  const double a = o.arm_armature_kgm2;
  const V z = V::UnitZ();

  RobotLink root;
  root.name = "robot_root";
  m.links.push_back(root);
  {
    RobotLink l;
    l.name = "base_x_link";
    l.mass_kg = o.base_link_mass_kg;
    l.inertia_com = BoxInertia(l.mass_kg, V(0.3, 0.3, 0.05));
    m.links.push_back(l);
  }
  m.links.push_back(CapsuleLink("panda_link0", o.link0_mass_kg, V(0, 0, 0.05), V(0, 0, 0.14), 0.06));
  m.links.push_back(CapsuleLink("panda_link1", 4.97, V(0, 0, -0.193), V(0, 0, 0), 0.06));
  m.links.push_back(CapsuleLink("panda_link2", 0.65, V(0, 0, 0), V(0, -0.316, 0), 0.06));
  m.links.push_back(CapsuleLink("panda_link3", 3.23, V(0, 0, 0), V(0.0825, 0, 0), 0.06));
  m.links.push_back(CapsuleLink("panda_link4", 3.59, V(0, 0, 0), V(-0.0825, 0.384, 0), 0.06));
  m.links.push_back(CapsuleLink("panda_link5", 1.23, V(0, 0, 0), V(0, 0, 0), 0.06));
  m.links.push_back(CapsuleLink("panda_link6", 1.67, V(0, 0, 0), V(0.088, 0, 0), 0.05));
  m.links.push_back(CapsuleLink("panda_link7", 0.74, V(0, 0, 0), V(0, 0, 0.107), 0.045));
  {
    RobotLink l;
    l.name = "panda_link8";  // flange: massless frame
    m.links.push_back(l);
  }
  {
    RobotLink l;
    l.name = "panda_hand";
    l.mass_kg = 0.73;
    l.com = V(0, 0, 0.035);
    l.inertia_com = BoxInertia(0.73, V(0.06, 0.20, 0.07));
    l.capsules.push_back({V(0, -0.07, 0.03), V(0, 0.07, 0.03), 0.03});
    m.links.push_back(l);
  }
  for (int f = 0; f < 2; ++f) {
    const double s = f == 0 ? 1.0 : -1.0;  // pad side: finger1 at +y
    RobotLink l;
    l.name = m.finger_links[f];
    l.mass_kg = 0.015;
    l.com = V(0, s * 0.01, 0.025);
    l.inertia_com = BoxInertia(0.015, V(0.02, 0.02, 0.05));
    l.capsules.push_back({V(0, s * 0.01, 0.01), V(0, s * 0.01, 0.04), 0.01});
    m.links.push_back(l);
    const V lo(-0.01, f == 0 ? 0.0 : -0.02, 0.0), hi(0.01, f == 0 ? 0.02 : 0.0, 0.05);
    m.finger_cloud[f] = SampleBoxSurface(lo, hi, V(0, 0, 0.025), o.finger_cloud_points);
  }

  const double r = o.base_range_m;
  m.joints.push_back(Joint("base_x", T::kPrismatic, "robot_root", "base_x_link", V::Zero(),
                           V::Zero(), V::UnitX(), -r, r, o.base_effort_n, 1.0, 0.0));
  m.joints.push_back(Joint("base_y", T::kPrismatic, "base_x_link", "panda_link0", V::Zero(),
                           V::Zero(), V::UnitY(), -r, r, o.base_effort_n, 1.0, 0.0));
  const double hp = kPi / 2;
  m.joints.push_back(Joint("panda_joint1", T::kRevolute, "panda_link0", "panda_link1",
                           V(0, 0, 0.333), V(0, 0, 0), z, -2.8973, 2.8973, 87, 2.175, a));
  m.joints.push_back(Joint("panda_joint2", T::kRevolute, "panda_link1", "panda_link2",
                           V(0, 0, 0), V(-hp, 0, 0), z, -1.7628, 1.7628, 87, 2.175, a));
  m.joints.push_back(Joint("panda_joint3", T::kRevolute, "panda_link2", "panda_link3",
                           V(0, -0.316, 0), V(hp, 0, 0), z, -2.8973, 2.8973, 87, 2.175, a));
  m.joints.push_back(Joint("panda_joint4", T::kRevolute, "panda_link3", "panda_link4",
                           V(0.0825, 0, 0), V(hp, 0, 0), z, -3.0718, -0.0698, 87, 2.175, a));
  m.joints.push_back(Joint("panda_joint5", T::kRevolute, "panda_link4", "panda_link5",
                           V(-0.0825, 0.384, 0), V(-hp, 0, 0), z, -2.8973, 2.8973, 12, 2.61, a));
  m.joints.push_back(Joint("panda_joint6", T::kRevolute, "panda_link5", "panda_link6",
                           V(0, 0, 0), V(hp, 0, 0), z, -0.0175, 3.7525, 12, 2.61, a));
  m.joints.push_back(Joint("panda_joint7", T::kRevolute, "panda_link6", "panda_link7",
                           V(0.088, 0, 0), V(hp, 0, 0), z, -2.8973, 2.8973, 12, 2.61, a));
  m.joints.push_back(Joint("panda_joint8", T::kFixed, "panda_link7", "panda_link8",
                           V(0, 0, 0.107), V::Zero(), z, 0, 0, 0, 0, 0));
  m.joints.push_back(Joint("panda_hand_joint", T::kFixed, "panda_link8", "panda_hand",
                           V::Zero(), V(0, 0, -kPi / 4), z, 0, 0, 0, 0, 0));
  m.joints.push_back(Joint("panda_finger_joint1", T::kPrismatic, "panda_hand",
                           m.finger_links[0], V(0, 0, 0.0584), V::Zero(), V::UnitY(), 0,
                           0.04, 20, 0.2, o.finger_reflected_mass_kg));
  m.joints.push_back(Joint("panda_finger_joint2", T::kPrismatic, "panda_hand",
                           m.finger_links[1], V(0, 0, 0.0584), V::Zero(), -V::UnitY(), 0,
                           0.04, 20, 0.2, o.finger_reflected_mass_kg));
  m.actuated_joints = {"base_x",       "base_y",       "panda_joint1", "panda_joint2",
                       "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6",
                       "panda_joint7", "panda_finger_joint1", "panda_finger_joint2"};
  m.hand_tip_offset_m = o.hand_tip_offset_m;
  return m;
}

std::string PandaUrdf(const RobotModel& m) {
  std::ostringstream s;
  s.precision(10);
  s << "<?xml version=\"1.0\"?>\n<robot name=\"e2eaff_panda_xy\">\n";
  for (const auto& l : m.links) {
    s << "  <link name=\"" << l.name << "\">\n";
    if (l.mass_kg > 0) {
      const Eigen::Matrix3d& I = l.inertia_com;
      s << "    <inertial>\n      <origin xyz=\"" << l.com.x() << " " << l.com.y() << " "
        << l.com.z() << "\" rpy=\"0 0 0\"/>\n      <mass value=\"" << l.mass_kg
        << "\"/>\n      <inertia ixx=\"" << I(0, 0) << "\" ixy=\"" << I(0, 1) << "\" ixz=\""
        << I(0, 2) << "\" iyy=\"" << I(1, 1) << "\" iyz=\"" << I(1, 2) << "\" izz=\""
        << I(2, 2) << "\"/>\n    </inertial>\n";
    }
    s << "  </link>\n";
  }
  for (const auto& j : m.joints) {
    const char* type = j.type == RobotJointType::kFixed       ? "fixed"
                       : j.type == RobotJointType::kRevolute ? "revolute"
                                                             : "prismatic";
    s << "  <joint name=\"" << j.name << "\" type=\"" << type << "\">\n"
      << "    <parent link=\"" << j.parent << "\"/>\n    <child link=\"" << j.child
      << "\"/>\n    <origin xyz=\"" << j.origin_xyz.x() << " " << j.origin_xyz.y() << " "
      << j.origin_xyz.z() << "\" rpy=\"" << j.origin_rpy.x() << " " << j.origin_rpy.y()
      << " " << j.origin_rpy.z() << "\"/>\n";
    if (j.type != RobotJointType::kFixed) {
      s << "    <axis xyz=\"" << j.axis.x() << " " << j.axis.y() << " " << j.axis.z()
        << "\"/>\n    <limit lower=\"" << j.lower << "\" upper=\"" << j.upper
        << "\" effort=\"" << j.effort << "\" velocity=\"" << j.velocity << "\"/>\n";
      // Armature / reflected mass has no URDF field; recorded for readers.
      s << "    <!-- e2eaff armature=\"" << j.armature << "\" -->\n";
    }
    s << "  </joint>\n";
  }
  s << "</robot>\n";
  return s.str();
}

}  // namespace e2eaff::assets
