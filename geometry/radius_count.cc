#include "geometry/radius_count.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "absl/strings/str_cat.h"

namespace e2eaff::geometry {
namespace {

// Same formula in both variants (compiled with -ffp-contract=off).
inline float Dist2(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  return dx * dx + dy * dy + dz * dz;
}

constexpr int64_t kCellBits = 21;
constexpr int64_t kCellOffset = int64_t{1} << (kCellBits - 1);
constexpr int64_t kCellMax = (int64_t{1} << kCellBits) - 1;

absl::Status CheckRadius(float radius) {
  if (!std::isfinite(radius) || radius <= 0.0f) {
    return absl::InvalidArgumentError(absl::StrCat("radius ", radius, " must be finite and > 0"));
  }
  return absl::OkStatus();
}

absl::Status CheckPoints(const Points& pts, const char* what) {
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!pts[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(what, " point ", i, " is not finite"));
    }
  }
  return absl::OkStatus();
}

// Cell size slightly above the radius so that float rounding of the distance
// test can never accept a pair two cells apart.
inline double CellSize(float radius) { return static_cast<double>(radius) * (1.0 + 1e-5); }

inline int64_t CellCoord(float x, double inv_cell) {
  return static_cast<int64_t>(std::floor(static_cast<double>(x) * inv_cell)) + kCellOffset;
}

inline uint64_t PackKey(int64_t cx, int64_t cy, int64_t cz) {
  return (static_cast<uint64_t>(cz) << (2 * kCellBits)) | (static_cast<uint64_t>(cy) << kCellBits) |
         static_cast<uint64_t>(cx);
}

}  // namespace

absl::StatusOr<std::vector<int32_t>> RadiusCountsBruteForce(const Points& queries,
                                                            const Points& references,
                                                            float radius) {
  if (absl::Status s = CheckRadius(radius); !s.ok()) return s;
  if (absl::Status s = CheckPoints(queries, "query"); !s.ok()) return s;
  if (absl::Status s = CheckPoints(references, "reference"); !s.ok()) return s;
  const float r2 = radius * radius;
  std::vector<int32_t> counts(queries.size(), 0);
  for (size_t i = 0; i < queries.size(); ++i) {
    int32_t c = 0;
    for (const auto& r : references) c += Dist2(queries[i], r) <= r2 ? 1 : 0;
    counts[i] = c;
  }
  return counts;
}

absl::StatusOr<RadiusGrid> RadiusGrid::Build(const Points& references, float radius) {
  if (absl::Status s = CheckRadius(radius); !s.ok()) return s;
  if (absl::Status s = CheckPoints(references, "reference"); !s.ok()) return s;
  RadiusGrid grid;
  grid.radius_ = radius;
  const double inv_cell = 1.0 / CellSize(radius);
  const size_t n = references.size();
  std::vector<uint64_t> keys(n);
  for (size_t i = 0; i < n; ++i) {
    const int64_t c[3] = {CellCoord(references[i].x(), inv_cell),
                          CellCoord(references[i].y(), inv_cell),
                          CellCoord(references[i].z(), inv_cell)};
    for (int a = 0; a < 3; ++a) {
      // Leave one cell of room on each side for the neighbour search.
      if (c[a] < 1 || c[a] >= kCellMax) {
        return absl::InvalidArgumentError(
            absl::StrCat("reference point ", i, " coordinate ", references[i][a], " / radius ",
                         radius, " exceeds the grid range of +-", kCellOffset - 1, " cells"));
      }
    }
    keys[i] = PackKey(c[0], c[1], c[2]);
  }
  std::vector<int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int32_t a, int32_t b) { return keys[a] < keys[b] || (keys[a] == keys[b] && a < b); });
  grid.sorted_points_.reserve(n);
  for (size_t j = 0; j < n; ++j) {
    const uint64_t key = keys[order[j]];
    if (grid.cell_keys_.empty() || grid.cell_keys_.back() != key) {
      grid.cell_keys_.push_back(key);
      grid.cell_begin_.push_back(static_cast<int32_t>(j));
    }
    grid.sorted_points_.push_back(references[order[j]]);
  }
  grid.cell_begin_.push_back(static_cast<int32_t>(n));
  return grid;
}

int32_t RadiusGrid::Count(const Eigen::Vector3f& q) const {
  if (cell_keys_.empty()) return 0;
  const double inv_cell = 1.0 / CellSize(radius_);
  const int64_t cx = CellCoord(q.x(), inv_cell), cy = CellCoord(q.y(), inv_cell),
                cz = CellCoord(q.z(), inv_cell);
  // A query outside the grid range cannot be within one cell of a reference.
  if (cx < 0 || cy < 0 || cz < 0 || cx > kCellMax || cy > kCellMax || cz > kCellMax) return 0;
  const float r2 = radius_ * radius_;
  int32_t count = 0;
  for (int64_t dz = -1; dz <= 1; ++dz) {
    if (cz + dz < 0 || cz + dz > kCellMax) continue;
    for (int64_t dy = -1; dy <= 1; ++dy) {
      if (cy + dy < 0 || cy + dy > kCellMax) continue;
      // Cells (cx-1 .. cx+1, cy+dy, cz+dz) are consecutive keys.
      const uint64_t lo = PackKey(std::max<int64_t>(cx - 1, 0), cy + dy, cz + dz);
      const uint64_t hi = PackKey(std::min<int64_t>(cx + 1, kCellMax), cy + dy, cz + dz);
      auto it = std::lower_bound(cell_keys_.begin(), cell_keys_.end(), lo);
      for (; it != cell_keys_.end() && *it <= hi; ++it) {
        const size_t c = static_cast<size_t>(it - cell_keys_.begin());
        for (int32_t j = cell_begin_[c]; j < cell_begin_[c + 1]; ++j) {
          count += Dist2(q, sorted_points_[j]) <= r2 ? 1 : 0;
        }
      }
    }
  }
  return count;
}

std::vector<int32_t> RadiusGrid::Counts(const Points& queries) const {
  std::vector<int32_t> out(queries.size());
  for (size_t i = 0; i < queries.size(); ++i) out[i] = Count(queries[i]);
  return out;
}

absl::StatusOr<std::vector<int32_t>> RadiusCounts(const Points& queries, const Points& references,
                                                  float radius) {
  if (absl::Status s = CheckPoints(queries, "query"); !s.ok()) return s;
  absl::StatusOr<RadiusGrid> grid = RadiusGrid::Build(references, radius);
  if (!grid.ok()) return grid.status();
  return grid->Counts(queries);
}

}  // namespace e2eaff::geometry
