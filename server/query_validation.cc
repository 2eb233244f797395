#include "server/query_validation.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "server/task_names.h"

namespace e2eaff::server {

namespace {
absl::Status Invalid(const std::string& what) { return absl::InvalidArgumentError(what); }
}  // namespace

absl::StatusOr<ValidQuery> ValidateQueryRequest(const v1::QueryRequest& req, v1::Task served, int64_t max_points) {
  if (!v1::Task_IsValid(req.task())) {
    // proto3 enums are open: any int32 arrives. Name the number, not the
    // "unspecified" a switch over the known values would give.
    return Invalid(absl::StrCat("task = ", static_cast<int>(req.task()),
                                " is not a value of e2eaff.v1.Task (0 = any, i.e. the server's; 1 close_door, "
                                "2 open_door, 3 push_drawer, 4 pull_drawer)"));
  }
  if (req.task() != v1::TASK_UNSPECIFIED && req.task() != served) {
    return absl::FailedPreconditionError(absl::StrCat("task ", TaskName(req.task()),
                                                      " is not served here; this server serves ", TaskName(served)));
  }
  const v1::FloatArray& pts = req.points();
  if (pts.shape_size() != 2 || pts.shape(1) != 3) {
    return Invalid(absl::StrCat("points.shape must be [n, 3], got [", absl::StrJoin(pts.shape(), ", "), "]"));
  }
  const int64_t n = pts.shape(0);
  if (n < 16 || n > max_points) {
    return Invalid(absl::StrCat("points: n = ", n, " outside [16, ", max_points, "]"));
  }
  if (pts.values_size() != n * 3) {
    return Invalid(absl::StrCat("points has ", pts.values_size(), " values for shape [", n, ", 3]"));
  }
  ValidQuery q;
  q.points.resize(n);
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      const float v = pts.values(static_cast<int>(i * 3 + k));
      if (!std::isfinite(v)) {
        return Invalid(absl::StrCat("points.values[", i * 3 + k, "] = ", v, " is not a finite coordinate"));
      }
      if (std::fabs(v) > kMaxQueryCoordinateM) {
        return Invalid(absl::StrCat("points.values[", i * 3 + k, "] = ", v,
                                    " m is out of range: coordinates must be in [-", kMaxQueryCoordinateM, ", ",
                                    kMaxQueryCoordinateM, "] m"));
      }
      q.points[i][k] = v;
    }
  }
  if (req.target_mask_size() != 0) {
    if (req.target_mask_size() != n) {
      return Invalid(absl::StrCat("target_mask has ", req.target_mask_size(), " values for ", n, " points"));
    }
    q.mask.resize(n);
    bool any = false;
    for (int64_t i = 0; i < n; ++i) {
      const float m = req.target_mask(static_cast<int>(i));
      if (m != 0.f && m != 1.f) return Invalid(absl::StrCat("target_mask[", i, "] = ", m, " is not 0 or 1"));
      q.mask[i] = m != 0.f;
      any |= q.mask[i] != 0;
    }
    if (!any) return Invalid("target_mask marks no point as the target part");
  }
  return q;
}

}  // namespace e2eaff::server
