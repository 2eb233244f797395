// ServerMetrics: the server's Prometheus metrics (prometheus-cpp's registry
// and text format), served at GET /metrics by the HTTP front
// (server/http_dashboard.h) for scrapers such as the Kubernetes manifests'
// ServiceMonitor.
//
// Contract:
//  - ObserveQuery / ObserveInference record one event each: a latency in
//    seconds into a histogram (query: the whole Affordance.Query handler,
//    validation to answer; inference: one batched policy call of the rollout
//    hub) and, for queries, a counter by gRPC status code name.
//  - Scrape(snapshot) sets the gauges from the snapshot (taken by the caller
//    from Admin.Status and the query batcher, at scrape time) and returns the
//    text exposition format (version 0.0.4). Names, all prefixed e2eaff_:
//      iteration, env_steps_total (counter), env_steps_per_second,
//      success_train (mean of the per-object EMAs), policy_version,
//      model_version, uptime_seconds, workers_connected, query_queue_depth,
//      object_success_rate{object_id,split,subcategory},
//      object_buffer_records{object_id}, object_buffer_capacity{object_id},
//      queries_total{code}, query_latency_seconds (histogram),
//      inference_latency_seconds (histogram).
// Units: seconds, environment steps, shares in [0, 1].
// Thread-safety: every method is thread-safe (gRPC handlers, the hub's
// thread and HTTP handlers call them).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "e2eaff/v1/admin.pb.h"

namespace e2eaff::server {

struct MetricsSnapshot {
  v1::StatusResponse status;
  int64_t query_queue_depth = 0;
};

class ServerMetrics {
 public:
  ServerMetrics();
  ~ServerMetrics();
  ServerMetrics(const ServerMetrics&) = delete;
  ServerMetrics& operator=(const ServerMetrics&) = delete;

  void ObserveQuery(double seconds, absl::StatusCode code);
  void ObserveInference(double seconds);
  std::string Scrape(const MetricsSnapshot& snapshot);

 private:
  struct Impl;  // prometheus-cpp's registry and metric families
  std::unique_ptr<Impl> impl_;
};

}  // namespace e2eaff::server
