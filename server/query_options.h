// The server.query section of the run configuration: how Affordance.Query
// calls are batched (server/query_batcher.h runs them). Kept apart from the
// batcher so that the run-configuration parser (server/run_config.h) needs no
// LibTorch.
//
// Contract: FromJson rejects a non-object, unknown keys, values of the wrong
// JSON type and out-of-range values with INVALID_ARGUMENT naming
// "server.query.<field>"; absent keys keep the defaults below. Pure function.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace e2eaff::server {

struct QueryBatchOptions {
  bool batching = true;
  int max_batch_requests = 32;      // queries per forward pass
  int64_t max_batch_points = 65536; // input points per forward pass (sum over queries)
  double max_delay_ms = 2;          // how long the oldest query may wait for company
  int max_queue = 64;               // waiting queries beyond which RESOURCE_EXHAUSTED
  double default_deadline_ms = 30000;  // for clients that set no deadline (also the cap)

  // Rejects unknown keys and bad values naming "server.query.<field>".
  static absl::StatusOr<QueryBatchOptions> FromJson(const nlohmann::json& j);
};

}  // namespace e2eaff::server
