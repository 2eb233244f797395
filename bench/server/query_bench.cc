// Affordance.Query latency and throughput against a running e2eaff-server
// (bench/server/query_bench.sh starts one with batching on and one with it
// off). For each concurrency C in --clients, C client threads (each with its
// own channel) send --points-point clouds back to back for --seconds after a
// short warm-up; every call's latency is recorded. Prints one row per C:
// p50, p99, mean latency (ms), queries/s and points/s, and errors by code.
// Not a test: it measures.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "bench/server/box_cloud_request.h"
#include "e2eaff/v1/affordance.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;


struct Row {
  int clients = 0;
  std::vector<double> ms;
  double seconds = 0;
  std::map<int, int> errors;
};

Row RunLevel(const std::string& address, int clients, int points, double seconds, double warmup_s) {
  Row row;
  row.clients = clients;
  std::vector<std::vector<double>> lat(clients);
  std::vector<std::map<int, int>> errs(clients);
  std::atomic<bool> measure{false}, stop{false};
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      grpc::ChannelArguments args;
      args.SetInt("grpc.channel_id", c);  // one connection per client
      args.SetMaxReceiveMessageSize(64 << 20);
      auto stub = e2eaff::v1::Affordance::NewStub(
          grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
      const e2eaff::v1::QueryRequest req = e2eaff::bench::BoxCloudRequest(points, 1000 + c);
      while (!stop) {
        grpc::ClientContext ctx;
        ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
        e2eaff::v1::QueryResponse resp;
        const auto t0 = Clock::now();
        grpc::Status st = stub->Query(&ctx, req, &resp);
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!measure) continue;
        if (st.ok()) lat[c].push_back(ms);
        else errs[c][st.error_code()]++;
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(warmup_s));
  measure = true;
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  measure = false;
  row.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  stop = true;
  for (auto& t : threads) t.join();
  for (int c = 0; c < clients; ++c) {
    row.ms.insert(row.ms.end(), lat[c].begin(), lat[c].end());
    for (auto [k, v] : errs[c]) row.errors[k] += v;
  }
  std::sort(row.ms.begin(), row.ms.end());
  return row;
}

double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  const size_t i = std::min(sorted.size() - 1, static_cast<size_t>(q * (sorted.size() - 1) + 0.5));
  return sorted[i];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"query_bench: Affordance.Query latency / throughput against a running server"};
  std::string address = "127.0.0.1:50051", label;
  std::vector<int> clients = {1, 8, 32};
  int points = 2048;
  double seconds = 10, warmup = 2;
  app.add_option("--server", address)->capture_default_str();
  app.add_option("--clients", clients, "concurrency levels")->capture_default_str();
  app.add_option("--points", points)->capture_default_str();
  app.add_option("--seconds", seconds, "measured seconds per level")->capture_default_str();
  app.add_option("--warmup", warmup, "unmeasured seconds per level")->capture_default_str();
  app.add_option("--label", label, "printed in each row (e.g. batching on)");
  CLI11_PARSE(app, argc, argv);
  std::printf("%-14s %7s %9s %9s %9s %9s %11s %s\n", "label", "clients", "p50_ms", "p99_ms", "mean_ms", "query/s",
              "points/s", "errors");
  for (int c : clients) {
    Row r = RunLevel(address, c, points, seconds, warmup);
    double mean = 0;
    for (double v : r.ms) mean += v;
    mean = r.ms.empty() ? 0 : mean / r.ms.size();
    const double qps = r.ms.size() / r.seconds;
    std::string errs;
    for (auto [k, v] : r.errors) errs += "code" + std::to_string(k) + "=" + std::to_string(v) + " ";
    std::printf("%-14s %7d %9.1f %9.1f %9.1f %9.1f %11.0f %s\n", label.c_str(), c, Percentile(r.ms, 0.5),
                Percentile(r.ms, 0.99), mean, qps, qps * points, errs.empty() ? "-" : errs.c_str());
    std::fflush(stdout);
  }
  return 0;
}
