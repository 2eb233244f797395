#include "sim_worker/env.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <random>

#include <Simbody.h>
#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "sim_worker/collision.h"

namespace e2eaff::sim {

using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;

Isometry3d Pose::ToIsometry() const {
  Isometry3d x = Isometry3d::Identity();
  x.linear() = rotation.toRotationMatrix();
  x.translation() = position;
  return x;
}

Pose Pose::FromIsometry(const Isometry3d& x) {
  Pose p;
  p.position = x.translation();
  p.rotation = Eigen::Quaterniond(x.linear()).normalized();
  if (p.rotation.w() < 0) p.rotation.coeffs() *= -1.0;  // canonical sign
  return p;
}

namespace {

constexpr double kPi = 3.14159265358979323846;

Isometry3d ToEigen(const SimTK::Transform& x) {
  Isometry3d out = Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.linear()(i, j) = x.R().asMat33()(i, j);
    out.translation()[i] = x.p()[i];
  }
  return out;
}

SimTK::Transform ToSimTK(const Isometry3d& x) {
  SimTK::Mat33 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = x.linear()(i, j);
  SimTK::Transform out;
  out.updR().setRotationFromApproximateMat33(m);
  out.updP() = SimTK::Vec3(x.translation()[0], x.translation()[1], x.translation()[2]);
  return out;
}

inline Vector3d V(const SimTK::Vec3& v) { return Vector3d(v[0], v[1], v[2]); }
inline SimTK::Vec3 S(const Vector3d& v) { return SimTK::Vec3(v[0], v[1], v[2]); }

Isometry3d UrdfPose(const urdf::Pose& p) {
  Isometry3d x = Isometry3d::Identity();
  x.translation() = Vector3d(p.position.x, p.position.y, p.position.z);
  x.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  return x;
}

Isometry3d Rpy(const Vector3d& xyz, const Vector3d& rpy) {
  Isometry3d x = Isometry3d::Identity();
  x.translation() = xyz;
  x.linear() = (Eigen::AngleAxisd(rpy.z(), Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rpy.y(), Vector3d::UnitY()) *
                Eigen::AngleAxisd(rpy.x(), Vector3d::UnitX()))
                   .toRotationMatrix();
  return x;
}

// Motion of a 1-DOF joint: rotation about / translation along `axis` by q.
Isometry3d JointMotion(bool revolute, const Vector3d& axis, double q) {
  Isometry3d m = Isometry3d::Identity();
  if (revolute) {
    m.linear() = Eigen::AngleAxisd(q, axis.normalized()).toRotationMatrix();
  } else {
    m.translation() = axis.normalized() * q;
  }
  return m;
}

// Pose of `link` in the robot root frame for the actuated positions q (action
// order), from the RobotModel's joint table.
[[maybe_unused]] Isometry3d LinkInRoot(const assets::RobotModel& robot, const std::string& link,
                      const std::array<double, 11>& q) {
  std::map<std::string, double> qmap;
  for (int i = 0; i < 11; ++i) qmap[robot.actuated_joints[i]] = q[i];
  Isometry3d x = Isometry3d::Identity();
  std::string cur = link;
  while (cur != robot.links[0].name) {
    const assets::RobotJoint* j = nullptr;
    for (const auto& jj : robot.joints)
      if (jj.child == cur) j = &jj;
    if (j == nullptr) break;
    Isometry3d step = Rpy(j->origin_xyz, j->origin_rpy);
    if (j->type != assets::RobotJointType::kFixed) {
      step = step * JointMotion(j->type == assets::RobotJointType::kRevolute, j->axis, qmap[j->name]);
    }
    x = step * x;
    cur = j->parent;
  }
  return x;
}

struct MassAcc {
  double m = 0.0;
  Vector3d mc = Vector3d::Zero();
  Matrix3d inertia_origin = Matrix3d::Zero();
  void Add(double mass, const Vector3d& com, const Matrix3d& inertia_com) {
    m += mass;
    mc += mass * com;
    inertia_origin += inertia_com + mass * (com.squaredNorm() * Matrix3d::Identity() - com * com.transpose());
  }
};

SimTK::MassProperties ToMassProperties(const MassAcc& acc) {
  const double m = std::max(acc.m, 1e-4);
  const Vector3d com = acc.m > 0 ? Vector3d(acc.mc / acc.m) : Vector3d::Zero();
  Matrix3d I = acc.inertia_origin;
  // Keep it strictly physical (tiny isotropic floor).
  I += Matrix3d::Identity() * 1e-7;
  return SimTK::MassProperties(m, S(com),
                               SimTK::Inertia(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2)));
}

// A capsule of the robot in its Simbody body frame.
struct BodyCapsule {
  Vector3d a, b;
  double r;
  int role;  // −1 arm, 0 hand, 1 finger1, 2 finger2
};

struct RobotBody {
  SimTK::MobilizedBodyIndex mobod;
  const SimTK::MobilizedBody* mb = nullptr;
  double mass = 0.0;
  std::vector<BodyCapsule> capsules;
  Aabb local_bounds;  // of the capsules, body frame
};

enum class DofKind { kBase, kArm, kFinger };

struct Dof {
  const SimTK::MobilizedBody* mb = nullptr;
  int q_index = 0, u_index = 0;
  double lo = 0, hi = 0, effort = 0;
  double inertia = 1.0;  // armature or reflected + body mass (stability caps)
  DofKind kind = DofKind::kArm;
};

double Uniform(std::mt19937_64& rng) {  // [0, 1), portable
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

// Triangle trees of an object's body (object frame) and target (part frame),
// built once per TaskObject and shared by every env that uses it.
struct MeshTrees {
  TriangleBvh body, target;
};

std::shared_ptr<const MeshTrees> SharedMeshTrees(const assets::TaskObject* obj) {
  static std::mutex mu;
  static std::map<const assets::TaskObject*, std::weak_ptr<const MeshTrees>> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find(obj);
  if (it != cache.end()) {
    if (auto sp = it->second.lock()) return sp;
  }
  auto trees = std::make_shared<MeshTrees>();
  auto merge = [](const std::vector<assets::PartMesh>& meshes, TriangleBvh* bvh) {
    std::vector<Vector3d> v;
    std::vector<Eigen::Vector3i> t;
    for (const auto& m : meshes) {
      const int base = static_cast<int>(v.size());
      v.insert(v.end(), m.vertices.begin(), m.vertices.end());
      for (const auto& tri : m.triangles) t.push_back(tri + Eigen::Vector3i::Constant(base));
    }
    bvh->Build(v, t);
  };
  merge(obj->body.meshes, &trees->body);
  merge(obj->target.meshes, &trees->target);
  cache[obj] = trees;
  return trees;
}

}  // namespace

struct Env::Impl {
  std::shared_ptr<const assets::TaskObject> object;
  EnvConfig cfg;
  assets::RobotModel robot;
  double h = 0.0;
  double stop_stiffness_cap = 0.0;     // (stop_max_omega_h / h)^2, per unit inertia
  double contact_stiffness_cap = 0.0;  // (contact_max_omega_h / h)^2, per unit mass
  Vector3d part_axis_in_part = Vector3d::UnitZ();  // hinge or slide axis

  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  SimTK::State state;
  SimTK::Vector udot_buf;

  std::vector<RobotBody> bodies;
  std::array<Dof, 11> dofs;
  const SimTK::MobilizedBody* part_mb = nullptr;
  int part_q = 0, part_u = 0;
  bool part_revolute = true;
  double part_mass = 1.0, part_inertia = 1.0;
  Vector3d part_com = Vector3d::Zero();  // part frame
  const SimTK::MobilizedBody* hand_mb = nullptr;
  Isometry3d hand_in_body = Isometry3d::Identity();
  const SimTK::MobilizedBody* finger_mb[2] = {nullptr, nullptr};
  Isometry3d finger_in_body[2] = {Isometry3d::Identity(), Isometry3d::Identity()};
  // Per RobotModel link: its Simbody body (null = ground) and pose in it.
  std::vector<std::pair<const SimTK::MobilizedBody*, Isometry3d>> link_places;

  Isometry3d object_in_world = Isometry3d::Identity();
  Isometry3d root_in_world = Isometry3d::Identity();
  Vector3d handle_in_part = Vector3d::Zero();

  // Object collision geometry.
  std::vector<Obb> static_boxes;  // world
  std::vector<Aabb> static_box_bounds;
  Aabb static_bounds;
  std::vector<assets::CollisionBox> target_boxes;  // part frame
  Aabb target_local_bounds;                        // part frame
  std::shared_ptr<const MeshTrees> meshes;  // shared per object (mesh collision only)
  const TriangleBvh* static_mesh_ptr = nullptr;  // object frame
  const TriangleBvh* target_mesh_ptr = nullptr;  // part frame
  static const TriangleBvh& EmptyBvh() {
    static const TriangleBvh empty;
    return empty;
  }
  const TriangleBvh& static_mesh_ref() const { return static_mesh_ptr ? *static_mesh_ptr : EmptyBvh(); }
  const TriangleBvh& target_mesh_ref() const { return target_mesh_ptr ? *target_mesh_ptr : EmptyBvh(); }
  bool use_boxes = true;

  // Control state.
  std::array<double, 9> targets{};
  double finger_force[2] = {0, 0};
  std::array<double, 9> prev_actions{};
  double finger_actions[2] = {0, 0};
  int step = 0;
  bool episode_success = false;
  bool done = false;
  double q_at_reset = 0.0;  // for StepResult::part_displacement
  std::shared_ptr<const DemoStarts> demo;
  bool from_demo = false;   // this episode began from demo->states[start_step]
  int start_step = 0;
  std::optional<Vector3d> max_point_in_part;
  std::mt19937_64 rng;
  Observation obs;

  // Written by the force element during a substep (single-threaded per env).
  struct SubstepContacts {
    Vector3d sum[3];
    double fn[3];
    int count[3];
    double max_depth;
    int pairs;
    void Clear() {
      for (int i = 0; i < 3; ++i) sum[i].setZero(), fn[i] = 0, count[i] = 0;
      max_depth = 0;
      pairs = 0;
    }
  };
  mutable SubstepContacts sub;
  // Stick–slip anchors of gripper contacts on the target part (physics.
  // friction_model "anchored"), keyed by capsule and target box (−1: mesh):
  // the contact's start point on the part and on the robot body. Updated in
  // ApplyContact, which runs once per substep; an anchor not touched in a
  // substep is dropped (the contact broke).
  struct Anchor {
    Vector3d in_part, in_body;
    uint64_t seen = 0;
  };
  bool anchored_friction = false;
  mutable std::map<std::pair<const BodyCapsule*, int>, Anchor> anchors;
  mutable uint64_t substep_serial = 0;
  Env::Timing timing;

  absl::Status Build(uint64_t seed);
  void ComputeForces(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                     SimTK::Vector& mobility_forces) const;
  void ApplyContact(const SimTK::State& s, const RobotBody& rb, const BodyCapsule& cap,
                    const Contact& c, bool on_target, const Isometry3d& part_x,
                    SimTK::Vector_<SimTK::SpatialVec>& body_forces, int target_key = -1) const;
  Vector3d AnchoredFriction(const BodyCapsule& cap, int target_key, const Contact& c,
                            const SimTK::Transform& X, const Isometry3d& part_x, const Vector3d& vt, double fn,
                            double k_cap, double m_eff) const;
  void DoReset();
  absl::Status RestoreFull(const std::vector<double>& v);
  void RefreshObservation();
  RewardInputs MakeRewardInputs() const;
  absl::Status Advance(StepResult* out);
};

namespace {

class EnvForce : public SimTK::Force::Custom::Implementation {
 public:
  explicit EnvForce(const Env::Impl* env) : env_(env) {}
  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector& mobility_forces) const override {
    env_->ComputeForces(state, body_forces, mobility_forces);
  }
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }

 private:
  const Env::Impl* env_;
};

}  // namespace

// Stick–slip friction of one gripper contact: a tangential spring from the
// anchor on the part to the anchor on the body, stiffness at the contact's
// stability cap (k_cap / 2) with damping capped at m_eff / h; past μ·fn the
// force saturates and the part-side anchor is dragged to where the spring
// carries exactly μ·fn (sliding).
Vector3d Env::Impl::AnchoredFriction(const BodyCapsule& cap, int target_key, const Contact& c,
                                     const SimTK::Transform& X, const Isometry3d& part_x, const Vector3d& vt,
                                     double fn, double k_cap, double m_eff) const {
  const Isometry3d body_x = ToEigen(X);
  auto [it, fresh] = anchors.try_emplace({&cap, target_key});
  Anchor& an = it->second;
  if (fresh || an.seen + 1 < substep_serial) {
    an.in_part = part_x.inverse() * c.point;
    an.in_body = body_x.inverse() * c.point;
  }
  an.seen = substep_serial;
  const Vector3d n = c.normal;
  Vector3d dx = body_x * an.in_body - part_x * an.in_part;
  dx -= dx.dot(n) * n;
  const double k_t = 0.5 * k_cap;
  const double c_t = std::min(2.0 * std::sqrt(k_t * m_eff), m_eff / h);
  Vector3d ft = -k_t * dx - c_t * vt;
  const double limit = cfg.physics.friction * fn;
  const double mag = ft.norm();
  if (mag > limit && mag > 0) {
    ft *= limit / mag;
    const double dn = dx.norm();
    if (dn > 0 && k_t > 0) {  // slide: the spring keeps carrying the limit
      const Vector3d body_pt = body_x * an.in_body;
      an.in_part = part_x.inverse() * (body_pt - dx * (std::min(dn, limit / k_t) / dn));
    }
  }
  return ft;
}

void Env::Impl::ApplyContact(const SimTK::State& s, const RobotBody& rb, const BodyCapsule& cap,
                             const Contact& c, bool on_target, const Isometry3d& part_x,
                             SimTK::Vector_<SimTK::SpatialVec>& body_forces, int target_key) const {
  const PhysicsConfig& p = cfg.physics;
  const SimTK::Transform& X = rb.mb->getBodyTransform(s);
  const SimTK::SpatialVec& Vb = rb.mb->getBodyVelocity(s);
  const Vector3d o = V(X.p());
  const Vector3d r_rel = c.point - o;
  Vector3d v_rel = V(Vb[1]) + V(Vb[0]).cross(r_rel);
  double m_eff = rb.mass;
  Vector3d part_o = Vector3d::Zero();
  if (on_target) {
    const SimTK::SpatialVec& Vp = part_mb->getBodyVelocity(s);
    part_o = part_x.translation();
    v_rel -= V(Vp[1]) + V(Vp[0]).cross(c.point - part_o);
    // The part's mass as felt at the contact: I/r⊥² for a hinge (a light
    // door's edge feels far lighter than its mass), its mass for a slide.
    double m_part = part_mass;
    if (part_revolute) {
      const Vector3d a = part_x.linear() * part_axis_in_part;
      const Vector3d r = c.point - part_o;
      m_part = part_inertia / std::max((r - r.dot(a) * a).squaredNorm(), 1e-6);
    }
    m_eff = m_eff * m_part / (m_eff + m_part);  // reduced mass of the pair
  }
  const double vn = v_rel.dot(c.normal);
  const double depth_rate = -vn;
  // Hunt–Crossley k·δ^1.5 while its tangent stiffness 1.5·k·√δ stays below
  // (contact_max_omega_h / h)²·m_eff, linear with that stiffness beyond: a
  // stiff contact between light bodies would otherwise ring faster than the
  // step can follow (a grasped light door diverged at h = 1.28 ms).
  const double k_cap = contact_stiffness_cap * m_eff;
  const double d_star = (k_cap / (1.5 * p.contact_stiffness)) * (k_cap / (1.5 * p.contact_stiffness));
  const double f_el = c.depth <= d_star
                          ? p.contact_stiffness * c.depth * std::sqrt(c.depth)
                          : p.contact_stiffness * d_star * std::sqrt(d_star) + k_cap * (c.depth - d_star);
  // Damping capped for the step: 1.5·c·f_el ≤ m/h.
  double cdiss = p.contact_dissipation;
  if (f_el > 0) cdiss = std::min(cdiss, m_eff / (h * 1.5 * f_el));
  double fn = f_el * (1.0 + 1.5 * cdiss * depth_rate);
  if (fn <= 0) return;
  const Vector3d vt = v_rel - vn * c.normal;
  const double vt_norm = vt.norm();
  Vector3d ft;
  if (anchored_friction && on_target && cap.role >= 0) {
    ft = AnchoredFriction(cap, target_key, c, X, part_x, vt, fn, k_cap, m_eff);
  } else {
    const double vs = std::max(p.friction_smoothing_mps, p.friction * fn * h / m_eff);
    ft = -p.friction * fn * vt / std::max(vt_norm, vs);
  }
  const Vector3d F = fn * c.normal + ft;
  SimTK::SpatialVec& bf = body_forces[rb.mobod];
  bf[0] += S(r_rel.cross(F));
  bf[1] += S(F);
  if (on_target) {
    SimTK::SpatialVec& pf = body_forces[part_mb->getMobilizedBodyIndex()];
    pf[0] -= S((c.point - part_o).cross(F));
    pf[1] -= S(F);
    if (cap.role >= 0) {
      sub.sum[cap.role] += c.point;
      sub.fn[cap.role] += fn;
      sub.count[cap.role] += 1;
    }
  }
  sub.max_depth = std::max(sub.max_depth, c.depth);
  sub.pairs += 1;
}

void Env::Impl::ComputeForces(const SimTK::State& s,
                              SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                              SimTK::Vector& mobility_forces) const {
  const ControlConfig& cc = cfg.control;
  const PhysicsConfig& p = cfg.physics;
  const SimTK::Vector& q = s.getQ();
  const SimTK::Vector& u = s.getU();
  // Actuation and joint-limit stops.
  for (int i = 0; i < 11; ++i) {
    const Dof& d = dofs[i];
    const double qi = q[d.q_index], ui = u[d.u_index];
    double f;
    if (i < 9) {
      f = cc.pd_stiffness * (targets[i] - qi) - cc.pd_damping * ui;
      if (cc.clamp_pd_to_effort) f = std::clamp(f, -d.effort, d.effort);
    } else {
      f = finger_force[i - 9];
    }
    double ks, ds;
    switch (d.kind) {
      case DofKind::kBase: ks = p.base_stop_stiffness; ds = p.base_stop_damping; break;
      case DofKind::kFinger: ks = p.finger_stop_stiffness; ds = p.finger_stop_damping; break;
      default: ks = p.arm_stop_stiffness; ds = p.arm_stop_damping; break;
    }
    ds = std::min(ds, 0.5 * d.inertia / h);
    ks = std::min(ks, stop_stiffness_cap * d.inertia);
    if (qi < d.lo) f += ks * (d.lo - qi) - ds * std::min(ui, 0.0);
    if (qi > d.hi) f += ks * (d.hi - qi) - ds * std::max(ui, 0.0);
    mobility_forces[d.u_index] += f;
  }
  // Target joint: spring toward the start, Coulomb friction, limit stops.
  {
    const TaskConfig& t = cfg.task;
    const double qp = q[part_q], up = u[part_u];
    double f = std::clamp(-t.spring_stiffness * (qp - t.start_q), -t.spring_cap, t.spring_cap);
    const double vs = std::max(t.joint_friction_smoothing, t.joint_friction * h / part_inertia);
    f -= t.joint_friction * up / std::max(std::abs(up), vs);
    const double ds = std::min(p.part_stop_damping, 0.5 * part_inertia / h);
    const double ks = std::min(p.part_stop_stiffness, stop_stiffness_cap * part_inertia);
    if (qp < 0) f += ks * (0 - qp) - ds * std::min(up, 0.0);
    if (qp > object->q_open_limit) f += ks * (object->q_open_limit - qp) - ds * std::max(up, 0.0);
    mobility_forces[part_u] += f;
  }
  // Gravity.
  const Vector3d g(0, 0, -p.gravity_mps2);
  if (p.part_gravity) {
    part_mb->applyForceToBodyPoint(s, S(part_com), S(part_mass * g), body_forces);
  }
  if (p.robot_gravity) {
    for (const RobotBody& rb : bodies) {
      const SimTK::MassProperties& mp = rb.mb->getBodyMassProperties(s);
      rb.mb->applyForceToBodyPoint(s, mp.getMassCenter(), S(mp.getMass() * g), body_forces);
    }
  }
  // Contact: robot capsules against the object's boxes / meshes.
  const Isometry3d part_x = ToEigen(part_mb->getBodyTransform(s));
  Aabb target_bounds;
  std::vector<Obb>* target_obbs = nullptr;
  thread_local std::vector<Obb> tl_obbs;
  thread_local std::vector<Aabb> tl_obb_bounds;
  if (use_boxes) {
    tl_obbs.clear();
    tl_obb_bounds.clear();
    for (const auto& b : target_boxes) {
      const Isometry3d bx = part_x * b.box_in_frame;
      Obb o;
      o.rotation = bx.linear();
      o.center = bx.translation();
      o.half = b.half_extents_m;
      tl_obbs.push_back(o);
      tl_obb_bounds.push_back(o.Bounds());
      target_bounds.Extend(tl_obb_bounds.back());
    }
    target_obbs = &tl_obbs;
  } else if (!target_mesh_ref().empty()) {
    const Aabb& lb = target_mesh_ref().bounds();
    for (int c = 0; c < 8; ++c) {
      Vector3d corner((c & 1) ? lb.hi.x() : lb.lo.x(), (c & 2) ? lb.hi.y() : lb.lo.y(),
                      (c & 4) ? lb.hi.z() : lb.lo.z());
      target_bounds.Extend(part_x * corner);
    }
    target_bounds.Inflate(p.mesh_thickness_m);
  }
  const Isometry3d world_to_object = object_in_world.inverse();
  const Isometry3d world_to_part = part_x.inverse();
  for (const RobotBody& rb : bodies) {
    if (rb.capsules.empty()) continue;
    const Isometry3d X = ToEigen(rb.mb->getBodyTransform(s));
    // Body bounds in world from the local bounds' corners.
    Aabb wb;
    for (int c = 0; c < 8; ++c) {
      Vector3d corner((c & 1) ? rb.local_bounds.hi.x() : rb.local_bounds.lo.x(),
                      (c & 2) ? rb.local_bounds.hi.y() : rb.local_bounds.lo.y(),
                      (c & 4) ? rb.local_bounds.hi.z() : rb.local_bounds.lo.z());
      wb.Extend(X * corner);
    }
    const bool near_static = wb.Overlaps(static_bounds);
    const bool near_target = wb.Overlaps(target_bounds);
    if (!near_static && !near_target) continue;
    for (const BodyCapsule& cap : rb.capsules) {
      const Vector3d a = X * cap.a, b = X * cap.b;
      const Aabb cb = CapsuleBounds(a, b, cap.r);
      Contact c;
      if (use_boxes) {
        if (near_static && cb.Overlaps(static_bounds)) {
          for (size_t k = 0; k < static_boxes.size(); ++k) {
            if (cb.Overlaps(static_box_bounds[k]) && CapsuleBox(a, b, cap.r, static_boxes[k], &c))
              ApplyContact(s, rb, cap, c, false, part_x, body_forces);
          }
        }
        if (near_target && cb.Overlaps(target_bounds)) {
          for (size_t k = 0; k < target_obbs->size(); ++k) {
            if (cb.Overlaps(tl_obb_bounds[k]) && CapsuleBox(a, b, cap.r, (*target_obbs)[k], &c))
              ApplyContact(s, rb, cap, c, true, part_x, body_forces, static_cast<int>(k));
          }
        }
      } else {
        const double th = p.mesh_thickness_m;
        if (near_static && cb.Overlaps(static_bounds) &&
            static_mesh_ref().CapsuleQuery(world_to_object * a, world_to_object * b, cap.r, th, &c)) {
          c.point = object_in_world * c.point;
          c.normal = object_in_world.linear() * c.normal;
          ApplyContact(s, rb, cap, c, false, part_x, body_forces);
        }
        if (near_target && cb.Overlaps(target_bounds) &&
            target_mesh_ref().CapsuleQuery(world_to_part * a, world_to_part * b, cap.r, th, &c)) {
          c.point = part_x * c.point;
          c.normal = part_x.linear() * c.normal;
          ApplyContact(s, rb, cap, c, true, part_x, body_forces);
        }
      }
    }
  }
}

absl::Status Env::Impl::Build(uint64_t seed) {
  const assets::TaskObject& obj = *object;
  const PhysicsConfig& pc = cfg.physics;
  h = cfg.control.control_dt_s / pc.substeps;
  stop_stiffness_cap = (pc.stop_max_omega_h / h) * (pc.stop_max_omega_h / h);
  contact_stiffness_cap = (pc.contact_max_omega_h / h) * (pc.contact_max_omega_h / h);
  anchored_friction = pc.friction_model == "anchored";
  rng.seed(seed);

  // Collision source.
  const bool has_boxes = !obj.body.boxes.empty() || !obj.target.boxes.empty();
  bool has_meshes = false;
  for (const auto& m : obj.target.meshes) has_meshes |= !m.triangles.empty();
  for (const auto& m : obj.body.meshes) has_meshes |= !m.triangles.empty();
  if (pc.collision_source == "boxes") {
    if (!has_boxes) return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": physics.collision_source=boxes but the object has no collision boxes"));
    use_boxes = true;
  } else if (pc.collision_source == "meshes") {
    if (!has_meshes) return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": physics.collision_source=meshes but the object has no meshes"));
    use_boxes = false;
  } else {
    if (!has_boxes && !has_meshes) return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": no collision boxes and no meshes"));
    use_boxes = has_boxes;
  }
  if (IsDoorTask(cfg.task.task) != (obj.joint_kind == assets::JointKind::kRevolute))
    return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": task ", TaskName(cfg.task.task), " needs a ", IsDoorTask(cfg.task.task) ? "revolute" : "prismatic", " target joint"));
  if (!(obj.q_open_limit > 0)) return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": q_open_limit must be > 0, got ", obj.q_open_limit));
  if (cfg.task.start_q > obj.q_open_limit)
    return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": task.start_q ", cfg.task.start_q, " exceeds q_open_limit ", obj.q_open_limit));
  if (obj.joint_axis.norm() < 1e-9) return absl::InvalidArgumentError(absl::StrCat("object ", obj.id, ": joint_axis is zero"));

  // Placement: object front at x = 0, bottom at z = 0, centred in y.
  object_in_world = Isometry3d::Identity();
  object_in_world.translation() = Vector3d(-obj.bounds_max_in_object.x(),
                                           -0.5 * (obj.bounds_min_in_object.y() + obj.bounds_max_in_object.y()),
                                           -obj.bounds_min_in_object.z());
  handle_in_part = obj.handle_in_part;
  if (!obj.has_handle && handle_in_part.norm() == 0.0 && !obj.target.boxes.empty()) {
    Aabb b;
    for (const auto& box : obj.target.boxes) {
      const Obb o{box.box_in_frame.linear(), box.box_in_frame.translation(), box.half_extents_m};
      b.Extend(o.Bounds());
    }
    handle_in_part = 0.5 * (b.lo + b.hi);
  }
  const bool revolute = obj.joint_kind == assets::JointKind::kRevolute;
  const Vector3d axis = obj.joint_axis.normalized();
  const Isometry3d part_start = object_in_world * obj.joint_in_object * JointMotion(revolute, axis, cfg.task.start_q);
  const Vector3d handle_start = part_start * handle_in_part;
  root_in_world = Isometry3d::Identity();
  root_in_world.linear() = Eigen::AngleAxisd(kPi, Vector3d::UnitZ()).toRotationMatrix();
  root_in_world.translation() = handle_start +
                                Vector3d(cfg.placement.reach_m + cfg.placement.offset_x_m,
                                         cfg.placement.offset_y_m,
                                         -cfg.placement.handle_height_m + cfg.placement.offset_z_m);

  // Robot from its URDF text.
  const std::string urdf_text = assets::PandaUrdf(robot);
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_NONE);
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(urdf_text);
  if (!model) return absl::InternalError("robot URDF: urdfdom failed to parse the generated text");

  struct Plan {
    int parent = -1;  // −1 = ground
    Isometry3d X_PJ = Isometry3d::Identity();
    bool revolute = true;
    Vector3d axis = Vector3d::UnitZ();
    std::string joint;
    MassAcc mass;
    std::vector<BodyCapsule> capsules;
    double lo = 0, hi = 0, effort = 0;
  };
  std::vector<Plan> plans;
  struct Place { int body; Isometry3d link_in_body; };
  std::map<std::string, Place> places;
  places[model->getRoot()->name] = {-1, root_in_world};
  std::vector<urdf::LinkConstSharedPtr> stack = {model->getRoot()};
  auto role_of = [&](const std::string& link) {
    if (link == robot.hand_link) return 0;
    if (link == robot.finger_links[0]) return 1;
    if (link == robot.finger_links[1]) return 2;
    return -1;
  };
  std::string error;
  while (!stack.empty()) {
    urdf::LinkConstSharedPtr link = stack.back();
    stack.pop_back();
    for (const auto& j : link->child_joints) {
      const Place parent = places[link->name];
      const Isometry3d X = parent.link_in_body * UrdfPose(j->parent_to_joint_origin_transform);
      Place child;
      if (j->type == urdf::Joint::FIXED) {
        child = {parent.body, X};
      } else if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::PRISMATIC) {
        Plan pl;
        pl.parent = parent.body;
        pl.X_PJ = X;
        pl.revolute = j->type == urdf::Joint::REVOLUTE;
        pl.axis = Vector3d(j->axis.x, j->axis.y, j->axis.z).normalized();
        pl.joint = j->name;
        if (!j->limits) return absl::InternalError(absl::StrCat("robot URDF: joint ", j->name, " has no limits"));
        pl.lo = j->limits->lower;
        pl.hi = j->limits->upper;
        pl.effort = j->limits->effort;
        const assets::RobotJoint* rj = robot.FindJoint(j->name);
        if (rj != nullptr && rj->armature > 0) {
          if (pl.revolute) {
            const Matrix3d aa = pl.axis * pl.axis.transpose();
            pl.mass.inertia_origin += 0.5 * rj->armature * (Matrix3d::Identity() - aa) + rj->armature * aa;
          }
        }
        plans.push_back(pl);
        child = {static_cast<int>(plans.size()) - 1, Isometry3d::Identity()};
      } else {
        return absl::InternalError(absl::StrCat("robot URDF: joint ", j->name, ": unsupported type"));
      }
      places[j->child_link_name] = child;
      urdf::LinkConstSharedPtr cl = model->getLink(j->child_link_name);
      if (!cl) return absl::InternalError(absl::StrCat("robot URDF: missing link ", j->child_link_name));
      if (child.body >= 0) {
        Plan& pl = plans[child.body];
        if (cl->inertial) {
          const Isometry3d ix = child.link_in_body * UrdfPose(cl->inertial->origin);
          Matrix3d I;
          I << cl->inertial->ixx, cl->inertial->ixy, cl->inertial->ixz, cl->inertial->ixy,
              cl->inertial->iyy, cl->inertial->iyz, cl->inertial->ixz, cl->inertial->iyz,
              cl->inertial->izz;
          pl.mass.Add(cl->inertial->mass, ix.translation(), ix.linear() * I * ix.linear().transpose());
        }
        if (const assets::RobotLink* rl = robot.FindLink(cl->name)) {
          if (pc.arm_links_collide || role_of(cl->name) >= 0) {
            for (const auto& c : rl->capsules)
              pl.capsules.push_back({child.link_in_body * c.a, child.link_in_body * c.b, c.radius_m, role_of(cl->name)});
          }
        }
      }
      stack.push_back(cl);
    }
  }
  // Prismatic reflected masses (added at the body's centre of mass).
  for (Plan& pl : plans) {
    const assets::RobotJoint* rj = robot.FindJoint(pl.joint);
    if (!pl.revolute && rj != nullptr && rj->armature > 0) {
      const Vector3d com = pl.mass.m > 0 ? Vector3d(pl.mass.mc / pl.mass.m) : Vector3d::Zero();
      pl.mass.Add(rj->armature, com, Matrix3d::Zero());
    }
  }

  // Simbody tree.
  std::vector<SimTK::MobilizedBodyIndex> mobods;
  for (size_t i = 0; i < plans.size(); ++i) {
    const Plan& pl = plans[i];
    SimTK::MobilizedBody& parent = pl.parent < 0 ? static_cast<SimTK::MobilizedBody&>(matter.updGround())
                                                 : matter.updMobilizedBody(mobods[pl.parent]);
    const SimTK::Rotation align(SimTK::UnitVec3(S(pl.axis)), pl.revolute ? SimTK::CoordinateAxis(SimTK::ZAxis) : SimTK::CoordinateAxis(SimTK::XAxis));
    const SimTK::Transform X_PF = ToSimTK(pl.X_PJ) * SimTK::Transform(align);
    const SimTK::Transform X_BM(align);
    SimTK::Body::Rigid body(ToMassProperties(pl.mass));
    if (pl.revolute) {
      SimTK::MobilizedBody::Pin mb(parent, X_PF, body, X_BM);
      mobods.push_back(mb.getMobilizedBodyIndex());
    } else {
      SimTK::MobilizedBody::Slider mb(parent, X_PF, body, X_BM);
      mobods.push_back(mb.getMobilizedBodyIndex());
    }
  }
  // Target part.
  {
    MassAcc acc;
    auto add_box = [&](const Isometry3d& x, const Vector3d& half) {
      const double m = pc.part_density_kgpm3 * 8 * half.x() * half.y() * half.z();
      Matrix3d I = Matrix3d::Zero();
      I(0, 0) = m / 3 * (half.y() * half.y() + half.z() * half.z());
      I(1, 1) = m / 3 * (half.x() * half.x() + half.z() * half.z());
      I(2, 2) = m / 3 * (half.x() * half.x() + half.y() * half.y());
      acc.Add(m, x.translation(), x.linear() * I * x.linear().transpose());
    };
    if (!obj.target.boxes.empty()) {
      for (const auto& b : obj.target.boxes) add_box(b.box_in_frame, b.half_extents_m);
    } else {
      Aabb lb;
      for (const auto& m : obj.target.meshes)
        for (const auto& v : m.vertices) lb.Extend(v);
      Isometry3d x = Isometry3d::Identity();
      x.translation() = 0.5 * (lb.lo + lb.hi);
      Vector3d half = 0.5 * (lb.hi - lb.lo);
      half = half.cwiseMax(Vector3d::Constant(0.005));
      add_box(x, half);
    }
    if (acc.m < pc.part_min_mass_kg) {
      const double s = pc.part_min_mass_kg / acc.m;
      acc.m *= s;
      acc.mc *= s;
      acc.inertia_origin *= s;
    }
    part_mass = acc.m;
    part_com = acc.mc / acc.m;
    part_inertia = revolute ? axis.dot(acc.inertia_origin * axis) : acc.m;
    const SimTK::Rotation align(SimTK::UnitVec3(S(axis)), revolute ? SimTK::CoordinateAxis(SimTK::ZAxis) : SimTK::CoordinateAxis(SimTK::XAxis));
    const SimTK::Transform X_PF = ToSimTK(object_in_world * obj.joint_in_object) * SimTK::Transform(align);
    SimTK::Body::Rigid body(ToMassProperties(acc));
    if (revolute) {
      SimTK::MobilizedBody::Pin mb(matter.updGround(), X_PF, body, SimTK::Transform(align));
      part_mb = &matter.getMobilizedBody(mb.getMobilizedBodyIndex());
    } else {
      SimTK::MobilizedBody::Slider mb(matter.updGround(), X_PF, body, SimTK::Transform(align));
      part_mb = &matter.getMobilizedBody(mb.getMobilizedBodyIndex());
    }
    part_revolute = revolute;
    part_axis_in_part = axis.normalized();
  }
  SimTK::Force::Custom(forces, new EnvForce(this));
  forces.setNumberOfThreads(1);
  state = system.realizeTopology();
  system.realizeModel(state);

  // Bookkeeping: bodies, dofs, hand, fingers.
  for (size_t i = 0; i < plans.size(); ++i) {
    RobotBody rb;
    rb.mobod = mobods[i];
    rb.mb = &matter.getMobilizedBody(mobods[i]);
    rb.mass = std::max(plans[i].mass.m, 1e-3);
    rb.capsules = plans[i].capsules;
    for (const auto& c : rb.capsules) rb.local_bounds.Extend(CapsuleBounds(c.a, c.b, c.r));
    bodies.push_back(rb);
  }
  for (int i = 0; i < 11; ++i) {
    int found = -1;
    for (size_t k = 0; k < plans.size(); ++k)
      if (plans[k].joint == robot.actuated_joints[i]) found = static_cast<int>(k);
    if (found < 0) return absl::InternalError(absl::StrCat("robot: actuated joint ", robot.actuated_joints[i], " not in the URDF tree"));
    Dof& d = dofs[i];
    d.mb = bodies[found].mb;
    d.q_index = d.mb->getFirstQIndex(state);
    d.u_index = d.mb->getFirstUIndex(state);
    d.lo = plans[found].lo;
    d.hi = plans[found].hi;
    d.effort = plans[found].effort;
    d.kind = i < 2 ? DofKind::kBase : (i < 9 ? DofKind::kArm : DofKind::kFinger);
    const assets::RobotJoint* rj = robot.FindJoint(robot.actuated_joints[i]);
    d.inertia = d.kind == DofKind::kArm ? std::max(rj->armature, 1e-3) : bodies[found].mass;
  }
  part_q = part_mb->getFirstQIndex(state);
  part_u = part_mb->getFirstUIndex(state);
  {
    const Place hp = places[robot.hand_link];
    hand_mb = bodies[hp.body].mb;
    hand_in_body = hp.link_in_body;
    for (int f = 0; f < 2; ++f) {
      const Place fp = places[robot.finger_links[f]];
      finger_mb[f] = bodies[fp.body].mb;
      finger_in_body[f] = fp.link_in_body;
    }
  }

  for (const auto& l : robot.links) {
    auto it = places.find(l.name);
    if (it == places.end() || it->second.body < 0) {
      link_places.push_back({nullptr, it == places.end() ? root_in_world : it->second.link_in_body});
    } else {
      link_places.push_back({bodies[it->second.body].mb, it->second.link_in_body});
    }
  }
  // Object collision geometry.
  for (const auto& b : obj.body.boxes) {
    const Isometry3d x = object_in_world * b.box_in_frame;
    Obb o{x.linear(), x.translation(), b.half_extents_m};
    static_boxes.push_back(o);
    static_box_bounds.push_back(o.Bounds());
    static_bounds.Extend(static_box_bounds.back());
  }
  target_boxes = obj.target.boxes;
  if (!use_boxes) {
    meshes = SharedMeshTrees(object.get());
    static_mesh_ptr = &meshes->body;
    target_mesh_ptr = &meshes->target;
    static_bounds = Aabb();
    if (!static_mesh_ref().empty()) {
      const Aabb& lb = static_mesh_ref().bounds();
      for (int c = 0; c < 8; ++c) {
        Vector3d corner((c & 1) ? lb.hi.x() : lb.lo.x(), (c & 2) ? lb.hi.y() : lb.lo.y(),
                        (c & 4) ? lb.hi.z() : lb.lo.z());
        static_bounds.Extend(object_in_world * corner);
      }
      static_bounds.Inflate(pc.mesh_thickness_m);
    }
  }
  udot_buf.resize(state.getNU());
  DoReset();
  return absl::OkStatus();
}

void Env::Impl::DoReset() {
  const std::array<double, 11> pose = robot.DefaultPose();
  SimTK::Vector& q = state.updQ();
  SimTK::Vector& u = state.updU();
  for (int i = 0; i < 11; ++i) {
    double v = pose[i];
    const double noise = i < 9 ? cfg.reset.pose_noise : cfg.reset.finger_noise_m;
    if (noise > 0) v += noise * (2.0 * Uniform(rng) - 1.0);
    v = std::clamp(v, dofs[i].lo, dofs[i].hi);
    q[dofs[i].q_index] = v;
    if (i < 9) targets[i] = v;
  }
  for (int i = 0; i < u.size(); ++i) u[i] = 0.0;
  q[part_q] = cfg.task.start_q;
  state.setTime(0.0);
  finger_force[0] = finger_force[1] = 0.0;
  finger_actions[0] = finger_actions[1] = 0.0;
  prev_actions.fill(0.0);
  step = 0;
  episode_success = false;
  done = false;
  from_demo = false;
  start_step = 0;
  anchors.clear();
  if (cfg.reset.demo_start_share > 0) {
    const double pick = Uniform(rng), where = Uniform(rng);
    if (demo && !demo->states.empty() && pick < cfg.reset.demo_start_share) {
      const int n = std::min<int>(static_cast<int>(demo->states.size()),
                                  demo->first_success_step + cfg.reset.demo_tail_steps + 1);
      const int lo = cfg.reset.demo_window_steps > 0 ? std::max(0, n - cfg.reset.demo_window_steps) : 0;
      const int t = std::min(n - 1, lo + static_cast<int>(where * (n - lo)));
      if (RestoreFull(demo->states[t]).ok()) {
        // The episode gets its whole length from there: a start near the
        // demonstration's success is as long an episode as any other.
        from_demo = true;
        start_step = t;
        step = 0;
        episode_success = false;
        done = false;
      }
    }
  }
  state.invalidateAllCacheAtOrAbove(SimTK::Stage::Position);
  RefreshObservation();
  q_at_reset = obs.q;
}

absl::Status Env::Impl::RestoreFull(const std::vector<double>& v) {
  const int nq = state.getNQ(), nu = state.getNU();
  const size_t want = static_cast<size_t>(nq + nu) + targets.size() + 2 + prev_actions.size() + 2 + 4;
  if (v.size() != want)
    return absl::InvalidArgumentError(absl::StrCat("RestoreFullState: ", v.size(), " values, this env has ", want));
  for (double x : v) {
    if (!std::isfinite(x)) return absl::InvalidArgumentError("RestoreFullState: a value is not finite");
  }
  const int last_step = static_cast<int>(v[want - 4]);
  if (last_step < 0 || last_step >= cfg.task.episode_length)
    return absl::InvalidArgumentError(absl::StrCat("RestoreFullState: step ", last_step, " outside [0, ",
                                                   cfg.task.episode_length, ")"));
  size_t k = 0;
  SimTK::Vector& q = state.updQ();
  for (int i = 0; i < nq; ++i) q[i] = v[k++];
  SimTK::Vector& u = state.updU();
  for (int i = 0; i < nu; ++i) u[i] = v[k++];
  for (double& t : targets) t = v[k++];
  finger_force[0] = v[k++];
  finger_force[1] = v[k++];
  for (double& a : prev_actions) a = v[k++];
  finger_actions[0] = v[k++];
  finger_actions[1] = v[k++];
  step = static_cast<int>(v[k++]);
  episode_success = v[k++] != 0;
  done = v[k++] != 0;
  state.setTime(v[k++]);
  anchors.clear();
  state.invalidateAllCacheAtOrAbove(SimTK::Stage::Position);
  return absl::OkStatus();
}

RewardInputs Env::Impl::MakeRewardInputs() const {
  RewardInputs in;
  in.hand_tip = obs.hand_tip.position;
  const Isometry3d part_x = obs.part.ToIsometry();
  in.handle = part_x * handle_in_part;
  in.hand_rotation = obs.hand.rotation.toRotationMatrix();
  in.part_rotation = part_x.linear();
  in.q = obs.q;
  in.open_dir = object->open_dir;
  in.has_handle = object->has_handle;
  in.finger_action[0] = finger_actions[0];
  in.finger_action[1] = finger_actions[1];
  if (max_point_in_part) in.max_point = part_x * *max_point_in_part;
  return in;
}

void Env::Impl::RefreshObservation() {
  system.realize(state, SimTK::Stage::Velocity);
  const SimTK::Vector& q = state.getQ();
  const SimTK::Vector& u = state.getU();
  Observation& o = obs;
  o.object = Pose::FromIsometry(object_in_world);
  const Isometry3d part_x = ToEigen(part_mb->getBodyTransform(state));
  o.part = Pose::FromIsometry(part_x);
  const Isometry3d hand_x = ToEigen(hand_mb->getBodyTransform(state)) * hand_in_body;
  o.hand = Pose::FromIsometry(hand_x);
  o.hand_tip = Pose::FromIsometry(hand_x * Eigen::Translation3d(0, 0, robot.hand_tip_offset_m));
  o.finger1 = Pose::FromIsometry(ToEigen(finger_mb[0]->getBodyTransform(state)) * finger_in_body[0]);
  o.finger2 = Pose::FromIsometry(ToEigen(finger_mb[1]->getBodyTransform(state)) * finger_in_body[1]);
  o.root_position = root_in_world.translation();
  o.q = q[part_q];
  o.qdot = u[part_u];
  for (int i = 0; i < 11; ++i) o.robot_q[i] = q[dofs[i].q_index];

  std::array<double, kStateDim> s{};
  for (int i = 0; i < 9; ++i) {
    const Dof& d = dofs[i];
    s[i] = 2.0 * (q[d.q_index] - d.lo) / (d.hi - d.lo) - 1.0;
    s[9 + i] = u[d.u_index] * cfg.control.velocity_obs_scale;
  }
  s[18] = o.q;
  s[19] = o.qdot;
  const Vector3d hp = hand_x.translation() - o.root_position;
  s[20] = hp.x(); s[21] = hp.y(); s[22] = hp.z();
  s[23] = o.hand.rotation.w(); s[24] = o.hand.rotation.x();
  s[25] = o.hand.rotation.y(); s[26] = o.hand.rotation.z();
  const SimTK::Vec3 v_hand = hand_mb->findStationVelocityInGround(state, S(hand_in_body.translation()));
  const SimTK::Vec3 w_hand = hand_mb->getBodyAngularVelocity(state);
  for (int k = 0; k < 3; ++k) s[27 + k] = v_hand[k], s[30 + k] = w_hand[k];
  for (int i = 0; i < 9; ++i) s[33 + i] = prev_actions[i];
  if (cfg.task.stage_flag) {
    const double d = (o.hand_tip.position - part_x * handle_in_part).norm();
    s[42] = d <= cfg.task.dist_threshold ? 1.0 : 0.0;
  }
  const double clip = cfg.control.obs_clip;
  for (int i = 0; i < kStateDim; ++i) o.state[i] = static_cast<float>(std::clamp(s[i], -clip, clip));
}

absl::Status Env::Impl::Advance(StepResult* out) {
  const int n = cfg.physics.substeps;
  const int nu = state.getNU();
  out->contacts.clear();
  out->max_penetration_m = 0.0;
  out->num_contacts = 0;
  struct Last { bool touched = false; Vector3d point_in_part; double fn = 0; } last[3];
  state.invalidateAllCacheAtOrAbove(SimTK::Stage::Dynamics);
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) {
    sub.Clear();
    ++substep_serial;
    system.realize(state, SimTK::Stage::Acceleration);
    if (!anchors.empty()) {
      for (auto it = anchors.begin(); it != anchors.end();) it = it->second.seen == substep_serial ? std::next(it) : anchors.erase(it);
    }
    const SimTK::Vector& ud = state.getUDot();
    for (int i = 0; i < nu; ++i) udot_buf[i] = ud[i];
    if (sub.pairs > 0) {
      out->num_contacts += sub.pairs;
      out->max_penetration_m = std::max(out->max_penetration_m, sub.max_depth);
      const Isometry3d part_x = ToEigen(part_mb->getBodyTransform(state));
      const Isometry3d to_part = part_x.inverse();
      for (int r = 0; r < 3; ++r) {
        if (sub.count[r] == 0) continue;
        last[r].touched = true;
        last[r].point_in_part = to_part * (sub.sum[r] / sub.count[r]);
        last[r].fn = sub.fn[r];
      }
    }
    SimTK::Vector& u = state.updU();
    for (int i = 0; i < nu; ++i) u[i] += h * udot_buf[i];
    SimTK::Vector& q = state.updQ();
    for (int i = 0; i < nu; ++i) q[i] += h * u[i];  // all mobilizers: qdot = u
    state.updTime() += h;
  }
  const SimTK::Vector& q = state.getQ();
  const SimTK::Vector& u = state.getU();
  for (int i = 0; i < q.size(); ++i) {
    if (!std::isfinite(q[i]) || !std::isfinite(u[i]))
      return absl::InternalError(absl::StrCat("physics diverged at step ", step + 1, " of object ", object->id));
  }
  ++step;
  const auto t1 = std::chrono::steady_clock::now();
  RefreshObservation();
  const bool moving = std::abs(obs.qdot) > cfg.contacts.moving_qdot_threshold;
  if (!cfg.contacts.only_while_moving || moving) {
    for (int r = 0; r < 3; ++r) {
      if (!last[r].touched) continue;
      out->contacts.push_back({last[r].point_in_part, static_cast<GripperPart>(r), last[r].fn});
    }
  }
  out->step = step;
  out->obs = obs;
  // From the substeps' touches, not out->contacts: those may be filtered to
  // the moving part (contacts.only_while_moving), a held closed door is not.
  out->grasped = finger_actions[0] < 0 && finger_actions[1] < 0 && last[1].touched && last[2].touched;
  RewardInputs reward_in = MakeRewardInputs();
  reward_in.grasped = out->grasped;
  out->terms = ComputeReward(cfg.task, reward_in);
  out->reward = out->terms.total;
  out->success = SuccessAt(cfg.task, obs.q);
  out->near_handle = out->terms.d <= cfg.task.dist_threshold;
  out->part_displacement = std::abs(obs.q - q_at_reset);
  out->episode_from_demo = from_demo;
  out->episode_start_step = start_step;
  episode_success = episode_success || out->success;
  out->episode_success = episode_success;
  done = step >= cfg.task.episode_length;
  out->done = done;
  out->timeout = done;
  const auto t2 = std::chrono::steady_clock::now();
  timing.physics_s += std::chrono::duration<double>(t1 - t0).count();
  timing.outputs_s += std::chrono::duration<double>(t2 - t1).count();
  timing.steps += 1;
  return absl::OkStatus();
}

Env::Env() : impl_(std::make_unique<Impl>()) {}
Env::~Env() = default;

absl::StatusOr<std::unique_ptr<Env>> Env::Create(std::shared_ptr<const assets::TaskObject> object,
                                                 const EnvConfig& config, uint64_t seed) {
  if (!object) return absl::InvalidArgumentError("Env::Create: object is null");
  std::unique_ptr<Env> env(new Env());
  env->impl_->object = std::move(object);
  env->impl_->cfg = config;
  env->impl_->robot = assets::MakePandaModel();
  try {
    absl::Status s = env->impl_->Build(seed);
    if (!s.ok()) return s;
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("Env::Create: Simbody: ", e.what()));
  }
  return env;
}

const Observation& Env::Reset() {
  impl_->DoReset();
  return impl_->obs;
}

const Observation& Env::Reset(uint64_t seed) {
  impl_->rng.seed(seed);
  impl_->DoReset();
  return impl_->obs;
}

absl::Status Env::Step(const double* action, int size, StepResult* out) {
  Impl& m = *impl_;
  if (out == nullptr) return absl::InvalidArgumentError("Env::Step: out is null");
  if (m.done) return absl::FailedPreconditionError("Env::Step: episode done; call Reset()");
  const int want = action_dim();
  if (size != want)
    return absl::InvalidArgumentError(absl::StrCat("action: size must be ", want, ", got ", size));
  double a[kJointActionDim];
  for (int i = 0; i < size; ++i) {
    if (!std::isfinite(action[i]))
      return absl::InvalidArgumentError(absl::StrCat("action[", i, "]: not finite"));
    a[i] = std::clamp(action[i], -1.0, 1.0);
  }
  const ControlConfig& c = m.cfg.control;
  const double dt = c.control_dt_s;
  try {
    if (c.mode == ControlMode::kJoint) {
      for (int i = 0; i < 9; ++i) {
        m.targets[i] = std::clamp(m.targets[i] + a[i] * dt * c.action_scale, m.dofs[i].lo, m.dofs[i].hi);
        m.prev_actions[i] = a[i];
      }
      m.finger_actions[0] = a[9];
      m.finger_actions[1] = a[10];
    } else {
      // Base as in joint mode; hand-tip twist through damped least squares.
      double dbase[2];
      for (int i = 0; i < 2; ++i) {
        const double old = m.targets[i];
        const double rate = c.ee_base_speed_mps > 0 ? c.ee_base_speed_mps : c.action_scale;
        m.targets[i] = std::clamp(old + a[i] * dt * rate, m.dofs[i].lo, m.dofs[i].hi);
        dbase[i] = m.targets[i] - old;
      }
      m.system.realize(m.state, SimTK::Stage::Position);
      SimTK::Matrix J;
      const Vector3d tip_in_body = m.hand_in_body * Vector3d(0, 0, m.robot.hand_tip_offset_m);
      m.matter.calcFrameJacobian(m.state, m.hand_mb->getMobilizedBodyIndex(), S(tip_in_body), J);
      Eigen::Matrix<double, 6, 7> Ja;
      Eigen::Matrix<double, 6, 1> dx;
      for (int r = 0; r < 6; ++r) {
        for (int k = 0; k < 7; ++k) Ja(r, k) = J(r, m.dofs[2 + k].u_index);
        // rows 0–2 angular, 3–5 linear
        const double desired = r < 3 ? a[5 + r] * c.ee_max_angular_rps * dt : a[2 + (r - 3)] * c.ee_max_linear_mps * dt;
        dx(r) = desired - J(r, m.dofs[0].u_index) * dbase[0] - J(r, m.dofs[1].u_index) * dbase[1];
      }
      const Eigen::Matrix<double, 6, 6> A = Ja * Ja.transpose() + c.ik_damping * c.ik_damping * Eigen::Matrix<double, 6, 6>::Identity();
      const Eigen::Matrix<double, 7, 1> dq = Ja.transpose() * A.ldlt().solve(dx);
      const SimTK::Vector& qs = m.state.getQ();
      for (int k = 0; k < 7; ++k) {
        const Dof& d = m.dofs[2 + k];
        const double qk = qs[d.q_index], lead = c.ee_max_target_lead;
        const double t = std::clamp(m.targets[2 + k] + dq(k), qk - lead, qk + lead);
        m.targets[2 + k] = std::clamp(t, d.lo, d.hi);
      }
      for (int i = 0; i < 9; ++i) m.prev_actions[i] = a[i];
      m.finger_actions[0] = m.finger_actions[1] = c.binary_gripper ? (a[8] < 0 ? -1.0 : 1.0) : a[8];
    }
    m.finger_force[0] = m.finger_actions[0] * c.finger_effort_n;
    m.finger_force[1] = m.finger_actions[1] * c.finger_effort_n;
    return m.Advance(out);
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("Env::Step: Simbody: ", e.what()));
  }
}

const Observation& Env::observation() const { return impl_->obs; }
int Env::step_count() const { return impl_->step; }
absl::Status Env::SetStepCount(int step) {
  if (step < 0 || step >= impl_->cfg.task.episode_length)
    return absl::InvalidArgumentError(absl::StrCat("step count ", step, " outside [0, ", impl_->cfg.task.episode_length, ")"));
  impl_->step = step;
  return absl::OkStatus();
}
const EnvConfig& Env::config() const { return impl_->cfg; }
const assets::TaskObject& Env::object() const { return *impl_->object; }
const assets::RobotModel& Env::robot() const { return impl_->robot; }
int Env::action_dim() const {
  return impl_->cfg.control.mode == ControlMode::kJoint ? kJointActionDim : kEeActionDim;
}
Eigen::Isometry3d Env::object_in_world() const { return impl_->object_in_world; }
Eigen::Isometry3d Env::root_in_world() const { return impl_->root_in_world; }
Eigen::Vector3d Env::handle_in_world() const {
  return impl_->obs.part.ToIsometry() * impl_->handle_in_part;
}
void Env::SetMaxPoint(std::optional<Eigen::Vector3d> mp) { impl_->max_point_in_part = mp; }

std::vector<double> Env::FullState() const {
  const Impl& m = *impl_;
  std::vector<double> v;
  const SimTK::Vector& q = m.state.getQ();
  const SimTK::Vector& u = m.state.getU();
  for (int i = 0; i < q.size(); ++i) v.push_back(q[i]);
  for (int i = 0; i < u.size(); ++i) v.push_back(u[i]);
  v.insert(v.end(), m.targets.begin(), m.targets.end());
  v.push_back(m.finger_force[0]);
  v.push_back(m.finger_force[1]);
  v.insert(v.end(), m.prev_actions.begin(), m.prev_actions.end());
  v.push_back(m.finger_actions[0]);
  v.push_back(m.finger_actions[1]);
  v.push_back(m.step);
  v.push_back(m.episode_success ? 1 : 0);
  v.push_back(m.done ? 1 : 0);
  v.push_back(m.state.getTime());
  return v;
}

absl::Status Env::RestoreFullState(const std::vector<double>& full_state) {
  Impl& m = *impl_;
  if (auto st = m.RestoreFull(full_state); !st.ok()) return st;
  m.RefreshObservation();
  return absl::OkStatus();
}

void Env::SetDemoStarts(std::shared_ptr<const DemoStarts> demo) { impl_->demo = std::move(demo); }

bool Env::episode_from_demo() const { return impl_->from_demo; }

absl::Status Env::SetRobotPositions(const std::array<double, 11>& qv) {
  Impl& m = *impl_;
  SimTK::Vector& q = m.state.updQ();
  for (int i = 0; i < 11; ++i) {
    if (!std::isfinite(qv[i]) || qv[i] < m.dofs[i].lo - 1e-9 || qv[i] > m.dofs[i].hi + 1e-9)
      return absl::InvalidArgumentError(absl::StrCat("robot q[", i, "]=", qv[i], " outside [", m.dofs[i].lo, ", ", m.dofs[i].hi, "]"));
    q[m.dofs[i].q_index] = qv[i];
    if (i < 9) m.targets[i] = qv[i];
  }
  SimTK::Vector& u = m.state.updU();
  for (int i = 0; i < 11; ++i) u[m.dofs[i].u_index] = 0.0;
  m.RefreshObservation();
  return absl::OkStatus();
}

absl::Status Env::SetTargetJoint(double qv, double qdot) {
  Impl& m = *impl_;
  if (!std::isfinite(qv) || !std::isfinite(qdot) || qv < 0 || qv > m.object->q_open_limit)
    return absl::InvalidArgumentError(absl::StrCat("target q=", qv, " outside [0, ", m.object->q_open_limit, "]"));
  m.state.updQ()[m.part_q] = qv;
  m.state.updU()[m.part_u] = qdot;
  m.RefreshObservation();
  return absl::OkStatus();
}

const Env::Timing& Env::timing() const { return impl_->timing; }

std::vector<Pose> Env::LinkPoses() const {
  std::vector<Pose> out;
  for (const auto& [mb, x] : impl_->link_places) {
    out.push_back(Pose::FromIsometry(mb == nullptr ? x : ToEigen(mb->getBodyTransform(impl_->state)) * x));
  }
  return out;
}

std::array<double, 9> Env::pd_targets() const { return impl_->targets; }

}  // namespace e2eaff::sim
