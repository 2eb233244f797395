// A multi-host run on one machine: the real e2eaff-server in one network
// namespace and one real sim_worker in each of two others, joined by veth
// links (tests/integration/netns.h), talking gRPC over TLS with a bearer
// token. It checks that iterations complete with workers on both hosts, that
// the traffic uses only those links, that cutting one host's link drops its
// worker while training goes on with the other, and that the worker re-joins
// by itself once the link is back.
//
// Needs root (CAP_SYS_ADMIN) and iproute2; where the namespaces cannot be
// made the test is skipped with the failing command in the message.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "e2eaff/v1/admin.grpc.pb.h"
#include "rpc/credentials.h"
#include "tests/integration/netns.h"
#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

using std::chrono::seconds;
using Clock = std::chrono::steady_clock;
using Host = NetnsTopology::Host;

constexpr int kPort = 50051;  // free: the server namespace is new

double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

size_t CountOf(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

class MultiHost : public ::testing::Test {
 protected:
  void SetUp() override {
    NetnsTopology::RemoveStale();
    std::string why;
    if (!topo_.Create(&why)) {
      GTEST_SKIP() << "network namespaces cannot be created here (needs root / CAP_SYS_ADMIN and "
                      "iproute2), so the multi-host test is skipped: "
                   << why;
    }
    catalogue_ = SharedCatalogueDir();
    ASSERT_FALSE(catalogue_.empty()) << "catalogue generation failed";
    const char* t = std::getenv("TEST_TMPDIR");
    run_dir_ = std::string(t ? t : "/tmp") + "/e2eaff-it-" + std::to_string(getpid()) + "/multihost";
    std::filesystem::remove_all(run_dir_);
    std::filesystem::create_directories(run_dir_);
    cert_ = run_dir_ + "/server.crt";
    key_ = run_dir_ + "/server.key";
    token_ = run_dir_ + "/token";
    std::ofstream(token_) << "multihost-" << getpid() << "-token\n";
    // The certificate names the address the workers dial.
    CommandResult r = RunCommand(
        "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=e2eaff-server "
        "-addext subjectAltName=IP:" + NetnsTopology::ServerIp() + " -keyout " + key_ + " -out " + cert_);
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }

  void TearDown() override {
    for (auto& w : workers_) w->Signal(SIGKILL);
    server_.Signal(SIGKILL);
    workers_.clear();
    server_ = Process();
    topo_.Destroy();
  }

  std::string address() const { return NetnsTopology::ServerIp() + ":" + std::to_string(kPort); }

  bool StartServer(const nlohmann::json& config) {
    const std::string cfg = run_dir_ + "/config.json";
    std::ofstream(cfg) << config.dump(2);
    auto argv = topo_.ExecPrefix(NetnsTopology::kServer);
    for (const std::string& a :
         {BinaryPath("server/e2eaff-server"), std::string("--config"), cfg, std::string("--run-dir"), run_dir_,
          std::string("--listen"), address(), std::string("--token-file"), token_, std::string("--tls-cert"),
          cert_, std::string("--tls-key"), key_}) {
      argv.push_back(a);
    }
    return server_.Start(argv, run_dir_ + "/server.log");
  }

  bool StartWorker(Host h, const std::string& name) {
    auto argv = topo_.ExecPrefix(h);
    for (const std::string& a :
         {BinaryPath("sim_worker/sim_worker"), std::string("--server"), address(), std::string("--tls-ca"),
          cert_, std::string("--token-file"), token_, std::string("--name"), name, std::string("--cache-dir"),
          run_dir_ + "/cache-" + name, std::string("--max-envs"), std::string("8")}) {
      argv.push_back(a);
    }
    auto p = std::make_unique<Process>();
    if (!p->Start(argv, run_dir_ + "/" + name + ".log")) return false;
    workers_.push_back(std::move(p));
    return true;
  }

  // Admin.Status from inside the server's namespace (e2eaffctl over TLS with
  // the token); false when the server does not answer.
  bool Status(nlohmann::json* out) {
    CommandResult r = RunCommand(topo_.ShellPrefix(NetnsTopology::kServer) + BinaryPath("cli/e2eaffctl") +
                                     " status --json --server " + address() + " --tls-ca " + cert_ +
                                     " --token-file " + token_ + " --timeout " + std::to_string(static_cast<int>(3 * TimeScale())),
                                 false);
    if (r.exit_code != 0) return false;
    *out = nlohmann::json::parse(r.output, nullptr, false);
    return !out->is_discarded();
  }

  // Slots of the workers whose name starts with `prefix`; -1 when none is listed.
  static int Slots(const nlohmann::json& status, const std::string& prefix) {
    int slots = -1;
    for (const auto& w : status["workers"]) {
      if (w.value("name", "").rfind(prefix, 0) == 0) slots = std::max(slots, 0) + w.value("slots", 0);
    }
    return slots;
  }

  // Polls Status every 200 ms (each poll starts e2eaffctl) until `pred`
  // holds; leaves the last answer in *last.
  bool WaitForStatus(const std::function<bool(const nlohmann::json&)>& pred, std::chrono::milliseconds timeout,
                     nlohmann::json* last) {
    const auto deadline = Clock::now() + Scaled(timeout);
    do {
      nlohmann::json s;
      if (Status(&s)) {
        *last = s;
        if (pred(s)) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    } while (Clock::now() < deadline);
    return false;
  }

  std::string Logs() const {
    std::string all = "--- server.log\n" + ReadFile(run_dir_ + "/server.log");
    for (const char* n : {"hostA-0", "hostB-0"}) {
      all += std::string("--- ") + n + ".log\n" + ReadFile(run_dir_ + "/" + n + ".log");
    }
    return all;
  }

  NetnsTopology topo_;
  std::string catalogue_, run_dir_, cert_, key_, token_;
  Process server_;
  std::vector<std::unique_ptr<Process>> workers_;
};

TEST_F(MultiHost, TrainsAcrossHostsSurvivesALinkCutAndRejoins) {
  const auto t0 = Clock::now();
  auto cfg = TinyRunConfig(catalogue_);
  cfg["server"]["worker_timeout_s"] = 3 * TimeScale();
  ASSERT_TRUE(StartServer(cfg));
  ASSERT_TRUE(StartWorker(NetnsTopology::kHostA, "hostA-0"));
  ASSERT_TRUE(StartWorker(NetnsTopology::kHostB, "hostB-0"));
  nlohmann::json s;

  // 1. Iterations complete with workers on both hosts.
  ASSERT_TRUE(WaitForStatus([](const auto& st) { return Slots(st, "hostA-") > 0 && Slots(st, "hostB-") > 0; },
                            seconds(120), &s))
      << s.dump() << Logs();
  const int64_t it_both = s.value("iteration", int64_t{0});
  const int64_t rx_a0 = topo_.RxBytes(NetnsTopology::kHostA), rx_b0 = topo_.RxBytes(NetnsTopology::kHostB);
  const int64_t tx_a0 = topo_.TxBytes(NetnsTopology::kHostA), tx_b0 = topo_.TxBytes(NetnsTopology::kHostB);
  ASSERT_TRUE(WaitForStatus(
      [&](const auto& st) {
        return st.value("iteration", int64_t{0}) >= it_both + 2 && Slots(st, "hostA-") > 0 &&
               Slots(st, "hostB-") > 0;
      },
      seconds(60), &s))
      << s.dump() << Logs();
  std::cerr << "[multihost] iteration " << s.value("iteration", 0) << " with workers on both hosts after "
            << SecondsSince(t0) << " s\n";

  // 2. The traffic stays inside the namespaces: each host has only its
  // uplink (and lo), both links carried the training traffic, and the server
  // cannot be reached from the test's own (root) namespace.
  for (Host h : {NetnsTopology::kHostA, NetnsTopology::kHostB}) {
    CommandResult links = RunCommand(IpBinary() + " -n " + topo_.ns(h) + " -o link show", false);
    EXPECT_EQ(std::count(links.output.begin(), links.output.end(), '\n'), 2) << links.output;
    EXPECT_NE(links.output.find("uplink"), std::string::npos) << links.output;
  }
  // Both links carried both directions of the rollout traffic meanwhile.
  EXPECT_GT(topo_.RxBytes(NetnsTopology::kHostA), rx_a0 + 1000) << "no worker traffic on host A's link";
  EXPECT_GT(topo_.RxBytes(NetnsTopology::kHostB), rx_b0 + 1000) << "no worker traffic on host B's link";
  EXPECT_GT(topo_.TxBytes(NetnsTopology::kHostA), tx_a0 + 1000) << "no server traffic on host A's link";
  EXPECT_GT(topo_.TxBytes(NetnsTopology::kHostB), tx_b0 + 1000) << "no server traffic on host B's link";
  {
    auto channel = rpc::MakeChannel(address(), {cert_, ""});
    ASSERT_TRUE(channel.ok());
    auto admin = v1::Admin::NewStub(*channel);
    grpc::ClientContext ctx;
    rpc::AttachToken(ctx, ReadFile(token_).substr(0, ReadFile(token_).find('\n')));
    ctx.set_deadline(std::chrono::system_clock::now() + seconds(2));
    v1::StatusResponse resp;
    EXPECT_FALSE(admin->Status(&ctx, {}, &resp).ok()) << "the server is reachable from the root namespace";
  }

  // 3. Cut host A's link: its worker is dropped, training continues on B.
  std::string why;
  const size_t ended_before_cut = CountOf(ReadFile(run_dir_ + "/hostA-0.log"), "session ended");
  ASSERT_TRUE(topo_.SetLinkUp(NetnsTopology::kHostA, false, &why)) << why;
  const auto t_cut = Clock::now();
  ASSERT_TRUE(WaitForStatus([](const auto& st) { return Slots(st, "hostA-") < 0; }, seconds(30), &s))
      << s.dump() << Logs();
  std::cerr << "[multihost] host A's worker dropped " << SecondsSince(t_cut) << " s after link down\n";
  const int64_t it_cut = s.value("iteration", int64_t{0});
  const int64_t rx_a_cut = topo_.RxBytes(NetnsTopology::kHostA);
  ASSERT_TRUE(WaitForStatus(
      [&](const auto& st) { return st.value("iteration", int64_t{0}) >= it_cut + 2 && Slots(st, "hostB-") == 4; },
      seconds(60), &s))
      << s.dump() << Logs();
  EXPECT_LT(Slots(s, "hostA-"), 0);
  std::cerr << "[multihost] iteration " << s.value("iteration", 0) << " with host B alone\n";
  // The worker on the cut host notices by itself (gRPC keepalive on its
  // channel; nothing reaches it from the server) and retries joining.
  const std::string log_a = run_dir_ + "/hostA-0.log";
  ASSERT_TRUE(WaitFor([&] { return CountOf(ReadFile(log_a), "session ended") > ended_before_cut; }, seconds(30)))
      << Logs();
  std::cerr << "[multihost] host A's worker noticed the dead link " << SecondsSince(t_cut)
            << " s after link down\n";
  EXPECT_TRUE(workers_[0]->Running()) << "host A's worker exited instead of retrying";
  EXPECT_EQ(topo_.RxBytes(NetnsTopology::kHostA), rx_a_cut) << "traffic from host A passed a cut link";

  // 4. Restore the link: the same worker process re-joins by itself and
  // contributes again.
  ASSERT_TRUE(topo_.SetLinkUp(NetnsTopology::kHostA, true, &why)) << why;
  const auto t_up = Clock::now();
  ASSERT_TRUE(WaitForStatus([](const auto& st) { return Slots(st, "hostA-") > 0; }, seconds(60), &s))
      << s.dump() << Logs();
  const double rejoin_s = SecondsSince(t_up);
  const int64_t it_up = s.value("iteration", int64_t{0});
  const int64_t rx_a_up = topo_.RxBytes(NetnsTopology::kHostA);
  ASSERT_TRUE(WaitForStatus(
      [&](const auto& st) {
        return st.value("iteration", int64_t{0}) >= it_up + 2 && Slots(st, "hostA-") > 0 &&
               Slots(st, "hostB-") > 0;
      },
      seconds(60), &s))
      << s.dump() << Logs();
  EXPECT_GT(topo_.RxBytes(NetnsTopology::kHostA), rx_a_up);
  EXPECT_TRUE(workers_[0]->Running());
  EXPECT_TRUE(workers_[1]->Running());
  EXPECT_TRUE(server_.Running());
  std::cerr << "[multihost] host A's worker holds environments again " << rejoin_s
            << " s after link up; iteration " << s.value("iteration", 0) << " with both hosts; total "
            << SecondsSince(t0) << " s\n";
}

}  // namespace
}  // namespace e2eaff::testing
