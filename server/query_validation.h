// The checks of an Affordance.Query request, apart from the handler so that
// they are fuzzed without LibTorch or gRPC (tests/fuzz, query_request target).
//
// Contract: ValidateQueryRequest accepts a request only if its task is a
// value of e2eaff.v1.Task and either 0 (the server's) or `served`; points
// has shape [n, 3] with 16 <= n <= max_points and n * 3 values, each finite
// with |v| <= kMaxQueryCoordinateM; target_mask is empty or has n values,
// each 0 or 1, at least one 1. It then returns the points (metres, the
// request's frame) and the mask (empty = every point is the part).
// Otherwise: FAILED_PRECONDITION for a valid task that is not served,
// INVALID_ARGUMENT naming the field for everything else. Pure function.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "e2eaff/v1/affordance.pb.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::server {

// Far beyond any object (the CP normalises position and scale anyway); keeps
// float arithmetic on the cloud well away from overflow and precision loss.
inline constexpr float kMaxQueryCoordinateM = 1e4f;

struct ValidQuery {
  geometry::Points points;
  std::vector<uint8_t> mask;  // empty, or one 0/1 per point
};

absl::StatusOr<ValidQuery> ValidateQueryRequest(const v1::QueryRequest& req, v1::Task served, int64_t max_points);

}  // namespace e2eaff::server
