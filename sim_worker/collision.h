// Narrow and broad phase for the robot's capsules (spheres are capsules with
// a == b) against the object's oriented boxes and triangle soups.
//
// Contract:
//  - CapsuleBox / TriangleBvh::CapsuleQuery return true and fill a Contact
//    when the capsule overlaps the shape (depth > 0). Contact.normal is unit
//    and points from the shape towards the capsule (the direction in which the
//    capsule is pushed); Contact.point lies halfway through the overlap.
//  - The signed distance from a point to a convex shape is convex along a
//    segment, so the capsule's deepest point is found by golden-section search
//    on the segment parameter (exact up to ~1e-5 of the segment length).
//  - Triangle soups (open, double-sided meshes) collide as slabs of the given
//    thickness around every triangle; per query the deepest triangle counts.
//  - All functions are pure; TriangleBvh is immutable after Build and may be
//    shared between threads. Units: metres; frames as documented per call.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace e2eaff::sim {

struct Aabb {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e30);
  void Extend(const Eigen::Vector3d& p) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  void Extend(const Aabb& b) { lo = lo.cwiseMin(b.lo); hi = hi.cwiseMax(b.hi); }
  void Inflate(double r) { lo.array() -= r; hi.array() += r; }
  bool Overlaps(const Aabb& b) const {
    return (lo.array() <= b.hi.array()).all() && (b.lo.array() <= hi.array()).all();
  }
};

// Oriented box: world (or any common) frame.
struct Obb {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // columns = box axes
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  Aabb Bounds() const;
};

struct Contact {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double depth = 0.0;
};

Aabb CapsuleBounds(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r);

// Signed distance from p to the box (negative inside); outward unit normal of
// the nearest surface feature and the nearest surface point.
double PointBoxDistance(const Obb& box, const Eigen::Vector3d& p, Eigen::Vector3d* normal,
                        Eigen::Vector3d* closest);

bool CapsuleBox(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, const Obb& box,
                Contact* out);

// Distance from p to triangle (v0, v1, v2) and the closest point on it.
double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& v0,
                             const Eigen::Vector3d& v1, const Eigen::Vector3d& v2,
                             Eigen::Vector3d* closest);

// AABB tree over the triangles of a soup, in the mesh's own frame.
class TriangleBvh {
 public:
  void Build(const std::vector<Eigen::Vector3d>& vertices,
             const std::vector<Eigen::Vector3i>& triangles);
  bool empty() const { return tris_.empty(); }
  const Aabb& bounds() const { return nodes_.empty() ? empty_ : nodes_[0].box; }
  // Capsule (a, b, r) in the mesh frame against slabs of `thickness`.
  bool CapsuleQuery(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r,
                    double thickness, Contact* out) const;
  size_t num_triangles() const { return tris_.size(); }

 private:
  struct Node {
    Aabb box;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int first = 0, count = 0;   // leaf range into order_
  };
  struct Tri { Eigen::Vector3d v[3]; };
  int BuildNode(int first, int count, std::vector<Eigen::Vector3d>& centers);
  std::vector<Tri> tris_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
  Aabb empty_;
};

}  // namespace e2eaff::sim
