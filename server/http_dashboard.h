// HttpDashboard: the server's HTTP front (`e2eaff-server --http HOST:PORT`,
// off by default): the dashboard page, a JSON API behind each of its panels,
// and /metrics in the Prometheus text format. docs/DASHBOARD.md documents
// every endpoint; this header states the contract the tests hold it to.
//
// Endpoints (GET only; anything else 404 / 405 with a JSON {"error": ...}):
//   /                       the dashboard page (dashboard/index.html)
//   /static/<file>          its script, style and the vendored libraries
//   /api                    the list of endpoints
//   /api/status             Admin.Status as JSON (proto field names)
//   /api/curves             training curves (server/metrics_series.h):
//                           ?from=ITER&fields=a,b&max_points=N
//   /api/curves/fields      the curve names
//   /api/objects            the per-object table (success, buffer, split, ...)
//   /api/objects/<id>/map   an object's current affordance map: points
//                           (object frame, closed state, metres), scores,
//                           target mask, model version
//   /api/workers            the workers table (+ env steps each)
//   /api/config             the run's configuration
//   /metrics                Prometheus text format (server/server_metrics.h)
// Errors: 400 naming the bad parameter, 401 without the token, 404 for an
// unknown path or object (the id echoed cut to 64 bytes), 503 when a source
// is not available in this mode (curves in serve mode).
// Auth: when the server has a token (--token-file), every /api and /metrics
// request needs it, as "Authorization: Bearer <token>" or "?token=<token>"
// (the page passes the one it was opened with; Prometheus scrapes with a
// bearer token); the page and /static need none (they hold no run data).
// Listen: "HOST:PORT", ":PORT" or "PORT" (127.0.0.1 when no host is given);
// port 0 picks a free one (port() tells). The socket is bound without
// SO_REUSEPORT, so a port in use is an error, not a shared port.
// Threading: Start serves from its own threads (a pool of 4); the sources
// must be thread-safe. The destructor stops serving and joins them.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "e2eaff/v1/admin.pb.h"
#include "e2eaff/v1/affordance.pb.h"
#include "server/metrics_series.h"
#include "server/server_metrics.h"

namespace httplib {
class Server;
}

namespace e2eaff::server {

struct DashboardSources {
  std::function<v1::StatusResponse()> status;                                    // required
  std::function<absl::StatusOr<v1::ObjectMapResponse>(const std::string&)> object_map;  // required
  std::function<int64_t()> query_queue_depth;                                    // may be empty
  const MetricsSeries* curves = nullptr;  // null: no curves in this mode (503)
  ServerMetrics* metrics = nullptr;       // null: /metrics answers 503
  nlohmann::json config;                  // the run configuration as loaded
};

class HttpDashboard {
 public:
  static absl::StatusOr<std::unique_ptr<HttpDashboard>> Start(const std::string& listen, std::string token,
                                                              DashboardSources sources);
  ~HttpDashboard();
  HttpDashboard(const HttpDashboard&) = delete;
  HttpDashboard& operator=(const HttpDashboard&) = delete;

  int port() const { return port_; }
  const std::string& host() const { return host_; }

 private:
  HttpDashboard() = default;
  void Route();

  std::string host_;
  int port_ = 0;
  std::string token_;
  DashboardSources src_;
  std::unique_ptr<httplib::Server> http_;
  std::thread thread_;
};

// Splits "HOST:PORT", ":PORT" or "PORT" (host 127.0.0.1); INVALID_ARGUMENT
// naming `flag` for anything else (a port outside 0..65535, no digits).
absl::StatusOr<std::pair<std::string, int>> ParseHttpListen(const std::string& listen, const std::string& flag);

}  // namespace e2eaff::server
