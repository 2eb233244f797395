// Fuzz target of the checks of an Affordance.Query request
// (server/query_validation.h).
//
// Input: a serialized v1::QueryRequest (unparsable bytes are dropped, as
// gRPC drops them), validated for a server of push_drawer with the default
// point limit. Checks, for every accepted request, the promises the batcher
// and the CP rely on: 16 <= n <= the limit points, each coordinate finite
// within the bound, a mask that is empty or one 0/1 per point with a 1, and
// that the accepted points are the request's values in order.
#include <cmath>

#include "absl/strings/str_cat.h"
#include "e2eaff/v1/affordance.pb.h"
#include "server/query_validation.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

int QueryRequestTarget(const uint8_t* data, size_t size) {
  v1::QueryRequest req;
  if (!req.ParseFromArray(data, static_cast<int>(size))) return 0;
  constexpr int64_t kMaxPoints = 16384;
  auto q = server::ValidateQueryRequest(req, v1::TASK_PUSH_DRAWER, kMaxPoints);
  if (!q.ok()) {
    const auto code = q.status().code();
    FuzzCheck(code == absl::StatusCode::kInvalidArgument || code == absl::StatusCode::kFailedPrecondition,
              absl::StrCat("unexpected status ", q.status().ToString()));
    FuzzCheck(!q.status().message().empty(), "a rejection without a message");
    return 0;
  }
  const int64_t n = static_cast<int64_t>(q->points.size());
  FuzzCheck(n >= 16 && n <= kMaxPoints, absl::StrCat("accepted ", n, " points"));
  FuzzCheck(req.points().values_size() == n * 3, "accepted a values count that is not 3n");
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      const float v = q->points[i][k];
      FuzzCheck(std::isfinite(v) && std::fabs(v) <= server::kMaxQueryCoordinateM, "accepted an out-of-range coordinate");
      FuzzCheck(v == req.points().values(static_cast<int>(i * 3 + k)), "a point differs from the request's");
    }
  }
  if (!q->mask.empty()) {
    FuzzCheck(static_cast<int64_t>(q->mask.size()) == n, "mask size differs from the point count");
    bool any = false;
    for (uint8_t m : q->mask) {
      FuzzCheck(m == 0 || m == 1, "mask value not 0/1");
      any |= m == 1;
    }
    FuzzCheck(any, "accepted a mask without a target point");
  }
  return 0;
}

}  // namespace e2eaff::fuzz
