// Affordance.Query probe for the soak run (bench/soak/soak.py): one client
// sends a cabinet-sized point cloud every --period-ms for --seconds (or until
// SIGTERM) and writes one line per call to stdout,
//
//   <unix time of the call's start, s> <latency, ms> <gRPC status code>
//
// so the soak can tell the calls made while a server was up from those made
// while it was down or restarting. The channel reconnects by itself; calls do
// not wait for a connection (fail fast), so a down server shows as code 14
// (UNAVAILABLE) at once rather than as one long call. Not a test: it records.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "bench/server/box_cloud_request.h"
#include "e2eaff/v1/affordance.grpc.pb.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"query_probe: one Affordance.Query every period, a line per call (time, latency, code)"};
  std::string address = "127.0.0.1:50051";
  int points = 2048, period_ms = 500, deadline_ms = 5000;
  double seconds = 0;
  app.add_option("--server", address)->capture_default_str();
  app.add_option("--points", points)->check(CLI::Range(1, 1 << 20))->capture_default_str();
  app.add_option("--period-ms", period_ms, "time between call starts")->check(CLI::Range(1, 600000))->capture_default_str();
  app.add_option("--deadline-ms", deadline_ms, "deadline of each call")->check(CLI::Range(1, 600000))->capture_default_str();
  app.add_option("--seconds", seconds, "stop after this long (0: until SIGTERM)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGINT, OnSignal);

  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  // Reconnect promptly after a server restart (the default backoff reaches 120 s).
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
  auto stub = e2eaff::v1::Affordance::NewStub(
      grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
  const e2eaff::v1::QueryRequest req = e2eaff::bench::BoxCloudRequest(points, 7);
  const auto start = std::chrono::steady_clock::now();
  auto next = start;
  while (!g_stop) {
    if (seconds > 0 && std::chrono::steady_clock::now() - start > std::chrono::duration<double>(seconds)) break;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(deadline_ms));
    e2eaff::v1::QueryResponse resp;
    const double wall_s =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    const auto t0 = std::chrono::steady_clock::now();
    const grpc::Status st = stub->Query(&ctx, req, &resp);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%.3f %.2f %d\n", wall_s, ms, static_cast<int>(st.error_code()));
    std::fflush(stdout);
    next += std::chrono::milliseconds(period_ms);
    const auto now = std::chrono::steady_clock::now();
    if (next < now) next = now;  // a slow call delays the next one, no burst
    while (!g_stop && std::chrono::steady_clock::now() < next) {
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(period_ms, 50)));
    }
  }
  return 0;
}
