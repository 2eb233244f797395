#include "server/server_metrics.h"

#include <mutex>
#include <sstream>

#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

namespace e2eaff::server {
namespace {

// Latency buckets, seconds: 0.5 ms to 10 s, about three per decade.
prometheus::Histogram::BucketBoundaries LatencyBuckets() {
  return {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10};
}

prometheus::Family<prometheus::Gauge>& Gauge(prometheus::Registry& r, const std::string& name,
                                             const std::string& help) {
  return prometheus::BuildGauge().Name("e2eaff_" + name).Help(help).Register(r);
}

}  // namespace

struct ServerMetrics::Impl {
  prometheus::Registry registry;
  prometheus::Histogram& query_latency =
      prometheus::BuildHistogram()
          .Name("e2eaff_query_latency_seconds")
          .Help("Affordance.Query handler latency, validation to answer, seconds")
          .Register(registry)
          .Add({}, LatencyBuckets());
  prometheus::Histogram& inference_latency =
      prometheus::BuildHistogram()
          .Name("e2eaff_inference_latency_seconds")
          .Help("One batched policy inference call of the rollout hub, seconds")
          .Register(registry)
          .Add({}, LatencyBuckets());
  prometheus::Family<prometheus::Counter>& queries =
      prometheus::BuildCounter()
          .Name("e2eaff_queries_total")
          .Help("Affordance.Query calls by gRPC status code")
          .Register(registry);
  prometheus::Counter& env_steps = prometheus::BuildCounter()
                                       .Name("e2eaff_env_steps_total")
                                       .Help("Environment steps of the run (resumed runs count from their checkpoint)")
                                       .Register(registry)
                                       .Add({});
  prometheus::Gauge& iteration = Gauge(registry, "iteration", "Training iterations completed").Add({});
  prometheus::Gauge& steps_per_s =
      Gauge(registry, "env_steps_per_second", "Environment steps per second over the last iteration").Add({});
  prometheus::Gauge& success = Gauge(registry, "success_train", "Mean training-object success EMA").Add({});
  prometheus::Gauge& policy_version = Gauge(registry, "policy_version", "Policy parameter version").Add({});
  prometheus::Gauge& model_version = Gauge(registry, "model_version", "Contact predictor version").Add({});
  prometheus::Gauge& uptime = Gauge(registry, "uptime_seconds", "Seconds since this server process started").Add({});
  prometheus::Gauge& workers = Gauge(registry, "workers_connected", "Simulation workers connected").Add({});
  prometheus::Gauge& queue_depth =
      Gauge(registry, "query_queue_depth", "Affordance queries waiting in the batcher").Add({});
  prometheus::Family<prometheus::Gauge>& object_success =
      Gauge(registry, "object_success_rate", "Per-object training success EMA");
  prometheus::Family<prometheus::Gauge>& object_records =
      Gauge(registry, "object_buffer_records", "Per-object contact-buffer records");
  prometheus::Family<prometheus::Gauge>& object_capacity =
      Gauge(registry, "object_buffer_capacity", "Per-object contact-buffer capacity");
  std::mutex scrape_mu;  // Scrape's read-modify-write of env_steps
  double env_steps_seen = 0;
};

ServerMetrics::ServerMetrics() : impl_(std::make_unique<Impl>()) {}
ServerMetrics::~ServerMetrics() = default;

void ServerMetrics::ObserveQuery(double seconds, absl::StatusCode code) {
  impl_->query_latency.Observe(seconds);
  impl_->queries.Add({{"code", absl::StatusCodeToString(code)}}).Increment();
}

void ServerMetrics::ObserveInference(double seconds) { impl_->inference_latency.Observe(seconds); }

std::string ServerMetrics::Scrape(const MetricsSnapshot& snap) {
  Impl& m = *impl_;
  const v1::StatusResponse& s = snap.status;
  {
    std::lock_guard<std::mutex> lock(m.scrape_mu);
    const double steps = static_cast<double>(s.env_steps());
    if (steps > m.env_steps_seen) {
      m.env_steps.Increment(steps - m.env_steps_seen);
      m.env_steps_seen = steps;
    }
  }
  m.iteration.Set(static_cast<double>(s.iteration()));
  m.steps_per_s.Set(s.env_steps_per_second());
  m.success.Set(s.mean_success_train());
  m.policy_version.Set(static_cast<double>(s.policy_version()));
  m.model_version.Set(static_cast<double>(s.model_version()));
  m.uptime.Set(s.uptime_seconds());
  m.workers.Set(static_cast<double>(s.workers_size()));
  m.queue_depth.Set(static_cast<double>(snap.query_queue_depth));
  for (const auto& o : s.objects()) {
    m.object_success.Add({{"object_id", o.object_id()}, {"split", o.split()}, {"subcategory", o.subcategory()}})
        .Set(o.success_rate());
    m.object_records.Add({{"object_id", o.object_id()}}).Set(static_cast<double>(o.buffer_fill()));
    m.object_capacity.Add({{"object_id", o.object_id()}}).Set(static_cast<double>(o.buffer_capacity()));
  }
  std::ostringstream out;
  prometheus::TextSerializer().Serialize(out, m.registry.Collect());
  return out.str();
}

}  // namespace e2eaff::server
