#include "geometry/fps.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {
namespace {

// The one distance formula both variants use (fps.cc is compiled with
// -ffp-contract=off so that no FMA changes the rounding).
inline float Dist2(float ax, float ay, float az, float bx, float by, float bz) {
  const float dx = ax - bx, dy = ay - by, dz = az - bz;
  return dx * dx + dy * dy + dz * dz;
}

absl::Status CheckArgs(const Points& points, int64_t k, int64_t start) {
  const int64_t n = static_cast<int64_t>(points.size());
  if (n > std::numeric_limits<int32_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat("FPS: ", n, " points exceed int32 indices"));
  }
  if (k < 0 || k > n) {
    return absl::InvalidArgumentError(
        absl::StrCat("FPS: k = ", k, " not in [0, ", n, "] (number of points)"));
  }
  if (k > 0 && (start < 0 || start >= n)) {
    return absl::InvalidArgumentError(
        absl::StrCat("FPS: start_index ", start, " not in [0, ", n, ")"));
  }
  for (int64_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("FPS: point ", i, " is not finite"));
    }
  }
  return absl::OkStatus();
}

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kChosen = -1.0f;

}  // namespace

Points Gather(const Points& points, const std::vector<int32_t>& indices) {
  Points out;
  out.reserve(indices.size());
  for (int32_t i : indices) out.push_back(points[i]);
  return out;
}

absl::StatusOr<std::vector<int32_t>> FarthestPointSampleNaive(const Points& points, int64_t k,
                                                              int64_t start_index) {
  if (absl::Status s = CheckArgs(points, k, start_index); !s.ok()) return s;
  std::vector<int32_t> out;
  if (k == 0) return out;
  const size_t n = points.size();
  std::vector<float> mind(n, kInf);
  out.reserve(k);
  int32_t cur = static_cast<int32_t>(start_index);
  for (int64_t step = 0; step < k; ++step) {
    out.push_back(cur);
    mind[cur] = kChosen;
    if (step + 1 == k) break;
    const float px = points[cur].x(), py = points[cur].y(), pz = points[cur].z();
    float best = -2.0f;
    int32_t best_i = -1;
    for (size_t i = 0; i < n; ++i) {
      float m = mind[i];
      if (m == kChosen) continue;
      const float d = Dist2(points[i].x(), points[i].y(), points[i].z(), px, py, pz);
      if (d < m) {
        m = d;
        mind[i] = d;
      }
      if (m > best) {
        best = m;
        best_i = static_cast<int32_t>(i);
      }
    }
    cur = best_i;
  }
  return out;
}

namespace {

// Node of a median-split tree over the points; leaves hold contiguous ranges
// of the reordered arrays. Each node keeps its box and the max min-distance
// (with the original index holding it) over its subtree.
struct Node {
  float lo[3], hi[3];
  float max_mind = kInf;
  int32_t max_orig = -1;
  int32_t left = -1, right = -1, parent = -1;  // children; -1 for a leaf
  int32_t begin = 0, end = 0;
};

inline bool Better(float m, int32_t orig, float best_m, int32_t best_orig) {
  return m > best_m || (m == best_m && orig < best_orig);
}

class FpsTree {
 public:
  FpsTree(const Points& points, int leaf_size) : n_(static_cast<int32_t>(points.size())) {
    std::vector<Item> items(n_);
    for (int32_t i = 0; i < n_; ++i) items[i] = {points[i].x(), points[i].y(), points[i].z(), i};
    nodes_.reserve(2 * (n_ / std::max(1, leaf_size) + 1) + 1);
    Build(items, 0, n_, leaf_size, -1);
    order_.resize(n_);
    xs_.resize(n_);
    ys_.resize(n_);
    zs_.resize(n_);
    mind_.assign(n_, kInf);
    pos_of_.resize(n_);
    leaf_of_pos_.resize(n_);
    for (int32_t i = 0; i < n_; ++i) {
      order_[i] = items[i].orig;
      xs_[i] = items[i].p[0];
      ys_[i] = items[i].p[1];
      zs_[i] = items[i].p[2];
      pos_of_[order_[i]] = i;
    }
    for (size_t ni = 0; ni < nodes_.size(); ++ni) {
      if (nodes_[ni].left < 0) {
        for (int32_t i = nodes_[ni].begin; i < nodes_[ni].end; ++i) leaf_of_pos_[i] = static_cast<int32_t>(ni);
      }
    }
  }

  // Adds original point `orig` to the chosen set; returns the next farthest.
  int32_t Choose(int32_t orig) {
    const int32_t pos = pos_of_[orig];
    mind_[pos] = kChosen;
    px_ = xs_[pos];
    py_ = ys_[pos];
    pz_ = zs_[pos];
    Update(0);
    // The chosen point's leaf and ancestors may still name it as their max.
    int32_t ni = leaf_of_pos_[pos];
    RescanLeaf(ni, /*update=*/false);
    for (ni = nodes_[ni].parent; ni >= 0; ni = nodes_[ni].parent) Merge(ni);
    return nodes_[0].max_orig;
  }

 private:
  struct Item {
    float p[3];
    int32_t orig;
  };

  int32_t Build(std::vector<Item>& items, int32_t begin, int32_t end, int leaf_size, int32_t parent) {
    const int32_t id = static_cast<int32_t>(nodes_.size());
    nodes_.emplace_back();
    Node node;
    node.parent = parent;
    node.begin = begin;
    node.end = end;
    for (int a = 0; a < 3; ++a) {
      node.lo[a] = kInf;
      node.hi[a] = -kInf;
    }
    for (int32_t i = begin; i < end; ++i) {
      for (int a = 0; a < 3; ++a) {
        node.lo[a] = std::min(node.lo[a], items[i].p[a]);
        node.hi[a] = std::max(node.hi[a], items[i].p[a]);
      }
    }
    const float ext[3] = {node.hi[0] - node.lo[0], node.hi[1] - node.lo[1], node.hi[2] - node.lo[2]};
    if (end - begin > leaf_size && (ext[0] > 0 || ext[1] > 0 || ext[2] > 0)) {
      const int axis = ext[0] >= ext[1] ? (ext[0] >= ext[2] ? 0 : 2) : (ext[1] >= ext[2] ? 1 : 2);
      const int32_t mid = begin + (end - begin) / 2;
      std::nth_element(items.begin() + begin, items.begin() + mid, items.begin() + end,
                       [axis](const Item& a, const Item& b) {
                         return a.p[axis] < b.p[axis] || (a.p[axis] == b.p[axis] && a.orig < b.orig);
                       });
      node.left = Build(items, begin, mid, leaf_size, id);
      node.right = Build(items, mid, end, leaf_size, id);
    }
    nodes_[id] = node;
    return id;
  }

  void Merge(int32_t ni) {
    Node& n = nodes_[ni];
    const Node& l = nodes_[n.left];
    const Node& r = nodes_[n.right];
    if (Better(r.max_mind, r.max_orig, l.max_mind, l.max_orig)) {
      n.max_mind = r.max_mind;
      n.max_orig = r.max_orig;
    } else {
      n.max_mind = l.max_mind;
      n.max_orig = l.max_orig;
    }
  }

  void RescanLeaf(int32_t ni, bool update) {
    Node& b = nodes_[ni];
    float bmax = -2.0f;
    int32_t bmax_orig = -1;
    for (int32_t i = b.begin; i < b.end; ++i) {
      float m = mind_[i];
      if (update && m != kChosen) {
        const float d = Dist2(xs_[i], ys_[i], zs_[i], px_, py_, pz_);
        if (d < m) {
          m = d;
          mind_[i] = d;
        }
      }
      if (Better(m, order_[i], bmax, bmax_orig)) {
        bmax = m;
        bmax_orig = order_[i];
      }
    }
    b.max_mind = bmax;
    b.max_orig = bmax_orig;
  }

  // Lowers min-distances in the subtree by the current point; a subtree whose
  // box (shrunk by a rounding margin) is no nearer than its max min-distance
  // cannot change and is skipped.
  void Update(int32_t ni) {
    Node& n = nodes_[ni];
    const float dx = std::max({n.lo[0] - px_, 0.0f, px_ - n.hi[0]});
    const float dy = std::max({n.lo[1] - py_, 0.0f, py_ - n.hi[1]});
    const float dz = std::max({n.lo[2] - pz_, 0.0f, pz_ - n.hi[2]});
    const float lb = dx * dx + dy * dy + dz * dz;
    if (lb * kMargin >= n.max_mind) return;
    if (n.left < 0) {
      RescanLeaf(ni, /*update=*/true);
      return;
    }
    Update(n.left);
    Update(n.right);
    Merge(ni);
  }

  // The margin covers the float rounding of both the box bound and the
  // point distances, so skipping never hides a decrease.
  static constexpr float kMargin = 1.0f - 1e-5f;
  int32_t n_;
  std::vector<int32_t> order_, pos_of_, leaf_of_pos_;
  std::vector<Node> nodes_;
  std::vector<float> xs_, ys_, zs_, mind_;
  float px_ = 0, py_ = 0, pz_ = 0;
};

}  // namespace

absl::StatusOr<std::vector<int32_t>> FarthestPointSample(const Points& points, int64_t k,
                                                         const FpsOptions& options) {
  if (absl::Status s = CheckArgs(points, k, options.start_index); !s.ok()) return s;
  if (options.num_threads < 1) {
    return absl::InvalidArgumentError(absl::StrCat("FPS: num_threads ", options.num_threads, " < 1"));
  }
  if (options.leaf_size < 1) {
    return absl::InvalidArgumentError(absl::StrCat("FPS: leaf_size ", options.leaf_size, " < 1"));
  }
  std::vector<int32_t> out;
  if (k == 0) return out;
  FpsTree tree(points, options.leaf_size);
  out.reserve(k);
  int32_t cur = static_cast<int32_t>(options.start_index);
  for (int64_t step = 0; step < k; ++step) {
    out.push_back(cur);
    if (step + 1 == k) break;
    cur = tree.Choose(cur);
  }
  return out;
}

}  // namespace e2eaff::geometry
