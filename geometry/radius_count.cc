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
  const size_t n = references.size();
  if (n == 0) return grid;
  Eigen::Vector3d lo = references[0].cast<double>(), hi = lo;
  for (const auto& p : references) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  // Cell size slightly above the radius so that float rounding of the
  // distance test can never accept a pair two cells apart.
  double cell = static_cast<double>(radius) * (1.0 + 1e-5);
  const double max_cells = std::max<double>(65536.0, 8.0 * static_cast<double>(n));
  for (;;) {
    double cells = 1.0;
    for (int a = 0; a < 3; ++a) cells *= std::floor((hi[a] - lo[a]) / cell) + 1.0;
    if (cells <= max_cells) break;
    cell *= 2.0;
  }
  grid.cell_ = cell;
  grid.inv_cell_ = 1.0 / cell;
  grid.origin_ = lo;
  for (int a = 0; a < 3; ++a) grid.dims_[a] = static_cast<int64_t>(std::floor((hi[a] - lo[a]) / cell)) + 1;
  const int64_t num_cells = grid.dims_[0] * grid.dims_[1] * grid.dims_[2];
  std::vector<int32_t> cell_of(n);
  grid.cell_begin_.assign(num_cells + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = std::clamp<int64_t>(
          static_cast<int64_t>(std::floor((references[i][a] - lo[a]) * grid.inv_cell_)), 0, grid.dims_[a] - 1);
    }
    cell_of[i] = static_cast<int32_t>((c[2] * grid.dims_[1] + c[1]) * grid.dims_[0] + c[0]);
    grid.cell_begin_[cell_of[i] + 1]++;
  }
  for (int64_t c = 0; c < num_cells; ++c) grid.cell_begin_[c + 1] += grid.cell_begin_[c];
  std::vector<int32_t> fill(grid.cell_begin_.begin(), grid.cell_begin_.end() - 1);
  grid.sorted_points_.resize(n);
  for (size_t i = 0; i < n; ++i) grid.sorted_points_[fill[cell_of[i]]++] = references[i];
  return grid;
}

int32_t RadiusGrid::Count(const Eigen::Vector3f& q) const {
  if (sorted_points_.empty()) return 0;
  int64_t c[3];
  for (int a = 0; a < 3; ++a) {
    const double f = std::floor((static_cast<double>(q[a]) - origin_[a]) * inv_cell_);
    // More than one cell outside the grid: nothing within the radius.
    if (!(f >= -1.0 && f <= static_cast<double>(dims_[a]))) return 0;
    c[a] = static_cast<int64_t>(f);
  }
  const float r2 = radius_ * radius_;
  const int64_t x0 = std::max<int64_t>(c[0] - 1, 0), x1 = std::min<int64_t>(c[0] + 1, dims_[0] - 1);
  int32_t count = 0;
  for (int64_t z = std::max<int64_t>(c[2] - 1, 0); z <= std::min<int64_t>(c[2] + 1, dims_[2] - 1); ++z) {
    for (int64_t y = std::max<int64_t>(c[1] - 1, 0); y <= std::min<int64_t>(c[1] + 1, dims_[1] - 1); ++y) {
      const int64_t row = (z * dims_[1] + y) * dims_[0];
      const int32_t begin = cell_begin_[row + x0], end = cell_begin_[row + x1 + 1];
      for (int32_t j = begin; j < end; ++j) count += Dist2(q, sorted_points_[j]) <= r2 ? 1 : 0;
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
