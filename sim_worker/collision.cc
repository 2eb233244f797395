#include "sim_worker/collision.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace e2eaff::sim {
namespace {

constexpr double kInvPhi = 0.6180339887498949;

// Minimises a convex f on [0, 1] by golden-section search; returns t.
template <class F>
double GoldenMin(F&& f, double seg_len) {
  const double fa = f(0.0), fb = f(1.0);
  if (seg_len < 1e-9) return 0.0;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  const double tol = std::max(1e-6, 2e-5 / seg_len);
  while (hi - lo > tol) {
    if (f1 < f2) {
      hi = x2; x2 = x1; f2 = f1;
      x1 = hi - kInvPhi * (hi - lo); f1 = f(x1);
    } else {
      lo = x1; x1 = x2; f1 = f2;
      x2 = lo + kInvPhi * (hi - lo); f2 = f(x2);
    }
  }
  double t = 0.5 * (lo + hi);
  double ft = f(t);
  if (fa <= ft && fa <= fb) return 0.0;
  if (fb <= ft) return 1.0;
  return t;
}

}  // namespace

Aabb Obb::Bounds() const {
  const Eigen::Vector3d ext = rotation.cwiseAbs() * half;
  Aabb b;
  b.lo = center - ext;
  b.hi = center + ext;
  return b;
}

Aabb CapsuleBounds(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  Aabb box;
  box.lo = a.cwiseMin(b).array() - r;
  box.hi = a.cwiseMax(b).array() + r;
  return box;
}

double PointBoxDistance(const Obb& box, const Eigen::Vector3d& p, Eigen::Vector3d* normal,
                        Eigen::Vector3d* closest) {
  const Eigen::Vector3d local = box.rotation.transpose() * (p - box.center);
  const Eigen::Vector3d q = local.cwiseAbs() - box.half;
  if ((q.array() > 0).any()) {
    const Eigen::Vector3d c = local.cwiseMax(-box.half).cwiseMin(box.half);
    const Eigen::Vector3d d = local - c;
    const double dist = d.norm();
    if (normal) *normal = box.rotation * (d / dist);
    if (closest) *closest = box.center + box.rotation * c;
    return dist;
  }
  int k = 0;
  if (q[1] > q[k]) k = 1;
  if (q[2] > q[k]) k = 2;
  const double s = local[k] >= 0 ? 1.0 : -1.0;
  if (normal) *normal = box.rotation.col(k) * s;
  if (closest) {
    Eigen::Vector3d c = local;
    c[k] = s * box.half[k];
    *closest = box.center + box.rotation * c;
  }
  return q[k];
}

bool CapsuleBox(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, const Obb& box,
                Contact* out) {
  const Eigen::Vector3d ab = b - a;
  const double len = ab.norm();
  auto f = [&](double t) { return PointBoxDistance(box, a + t * ab, nullptr, nullptr); };
  const double t = GoldenMin(f, len);
  const Eigen::Vector3d p = a + t * ab;
  Eigen::Vector3d n, c;
  const double sd = PointBoxDistance(box, p, &n, &c);
  const double depth = r - sd;
  if (depth <= 0) return false;
  out->depth = depth;
  out->normal = n;
  out->point = p - n * (r - 0.5 * depth);
  return true;
}

double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                             const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                             Eigen::Vector3d* closest) {
  // Closest point on a triangle by Voronoi regions (Ericson, RTCD §5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  Eigen::Vector3d q;
  if (d1 <= 0 && d2 <= 0) {
    q = a;
  } else {
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
    if (d3 >= 0 && d4 <= d3) {
      q = b;
    } else if (vc <= 0 && d1 >= 0 && d3 <= 0) {
      q = a + ab * (d1 / (d1 - d3));
    } else if (d6 >= 0 && d5 <= d6) {
      q = c;
    } else if (vb <= 0 && d2 >= 0 && d6 <= 0) {
      q = a + ac * (d2 / (d2 - d6));
    } else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
      q = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    } else {
      const double denom = va + vb + vc;
      if (std::abs(denom) < 1e-300) {
        q = a;  // degenerate triangle
      } else {
        const double v = vb / denom, w = vc / denom;
        q = a + ab * v + ac * w;
      }
    }
  }
  if (closest) *closest = q;
  return (p - q).norm();
}

void TriangleBvh::Build(const std::vector<Eigen::Vector3d>& vertices,
                        const std::vector<Eigen::Vector3i>& triangles) {
  tris_.clear();
  nodes_.clear();
  for (const auto& t : triangles) {
    if ((t.array() < 0).any() || (t.array() >= static_cast<int>(vertices.size())).any()) continue;
    tris_.push_back({{vertices[t[0]], vertices[t[1]], vertices[t[2]]}});
  }
  order_.resize(tris_.size());
  std::iota(order_.begin(), order_.end(), 0);
  if (tris_.empty()) return;
  std::vector<Eigen::Vector3d> centers(tris_.size());
  for (size_t i = 0; i < tris_.size(); ++i)
    centers[i] = (tris_[i].v[0] + tris_[i].v[1] + tris_[i].v[2]) / 3.0;
  nodes_.reserve(2 * tris_.size());
  BuildNode(0, static_cast<int>(tris_.size()), centers);
}

int TriangleBvh::BuildNode(int first, int count, std::vector<Eigen::Vector3d>& centers) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(Node());
  Aabb box, cbox;
  for (int i = first; i < first + count; ++i) {
    for (const auto& v : tris_[order_[i]].v) box.Extend(v);
    cbox.Extend(centers[order_[i]]);
  }
  nodes_[index].box = box;
  if (count <= 4) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis = 0;
  const Eigen::Vector3d ext = cbox.hi - cbox.lo;
  if (ext[1] > ext[axis]) axis = 1;
  if (ext[2] > ext[axis]) axis = 2;
  const int mid = first + count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int x, int y) { return centers[x][axis] < centers[y][axis]; });
  const int l = BuildNode(first, mid - first, centers);
  const int r = BuildNode(mid, first + count - mid, centers);
  nodes_[index].left = l;
  nodes_[index].right = r;
  return index;
}

bool TriangleBvh::CapsuleQuery(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r,
                               double thickness, Contact* out) const {
  if (tris_.empty()) return false;
  const double reach = r + 0.5 * thickness;
  const Aabb q = CapsuleBounds(a, b, reach);
  const Eigen::Vector3d ab = b - a;
  const double len = ab.norm();
  bool hit = false;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (!n.box.Overlaps(q)) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const Tri& t = tris_[order_[i]];
        auto f = [&](double s) {
          return PointTriangleDistance(a + s * ab, t.v[0], t.v[1], t.v[2], nullptr);
        };
        const double s = GoldenMin(f, len);
        const Eigen::Vector3d p = a + s * ab;
        Eigen::Vector3d c;
        const double dist = PointTriangleDistance(p, t.v[0], t.v[1], t.v[2], &c);
        const double depth = reach - dist;
        if (depth <= 0 || (hit && depth <= out->depth)) continue;
        Eigen::Vector3d normal;
        if (dist > 1e-9) {
          normal = (p - c) / dist;
        } else {
          normal = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).normalized();
        }
        hit = true;
        out->depth = depth;
        out->normal = normal;
        out->point = p - normal * (r - 0.5 * depth);
      }
    } else if (top + 2 <= 128) {
      stack[top++] = n.left;
      stack[top++] = n.right;
    }
  }
  return hit;
}

}  // namespace e2eaff::sim
