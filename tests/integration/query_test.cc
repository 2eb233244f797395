// Affordance queries against real e2eaff-server processes over loopback gRPC,
// and the e2eaffctl commands that use them (query-affordance, dataset render,
// status, plot) run as real processes:
//  - a training server (no workers) answers Query / ObjectMap on the run's
//    generated objects; concurrent clients each get their own answer (equal
//    to the answer they get alone) and the server batched them;
//  - a serve-only server (--serve CHECKPOINT) answers queries, has no
//    Learner service, and under a tiny queue bound answers
//    RESOURCE_EXHAUSTED / DEADLINE_EXCEEDED, then keeps serving;
//  - query-affordance on meshes written here (mm, y up, groups) writes a PLY,
//    JSON and PNG that are read back and checked; every bad input exits
//    non-zero with a clear message and the server keeps serving;
//  - issue 17: cancelled queries leave the queue at once; long ids are cut
//    in error messages; bad enum values and out-of-range coordinates are
//    named; per-service health; Admin.Shutdown(checkpoint: false) writes no
//    checkpoint; `--serve CHECKPOINT` needs no --config in its run directory.
#include <signal.h>
#include <sys/wait.h>
#include <zlib.h>

#include <atomic>
#include <chrono>
#include <future>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "e2eaff/v1/affordance.grpc.pb.h"
#include "e2eaff/v1/learner.grpc.pb.h"
#include "geometry/obj_io.h"
#include "geometry/ply_io.h"
#include "rpc/credentials.h"
#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;
using std::chrono::seconds;

// ---------------------------------------------------------------- helpers

uint32_t U32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) |
         (uint32_t(uint8_t(s[at + 2])) << 8) | uint32_t(uint8_t(s[at + 3]));
}

// Minimal PNG decoder (RGB, 8 bit): checks signature and CRCs, inflates, unfilters.
std::vector<uint8_t> DecodePng(const std::string& png, int* w, int* h) {
  *w = *h = 0;
  if (png.size() < 8 || png.substr(0, 8) != std::string("\x89PNG\r\n\x1a\n", 8)) {
    ADD_FAILURE() << "not a PNG";
    return {};
  }
  size_t pos = 8;
  std::string idat;
  int channels = 0;
  while (pos + 12 <= png.size()) {
    const uint32_t len = U32(png, pos);
    const std::string type = png.substr(pos + 4, 4);
    const std::string data = png.substr(pos + 8, len);
    EXPECT_EQ(U32(png, pos + 8 + len), crc32(0, reinterpret_cast<const Bytef*>(png.data() + pos + 4), len + 4));
    if (type == "IHDR") {
      *w = static_cast<int>(U32(data, 0));
      *h = static_cast<int>(U32(data, 4));
      channels = data[9] == 2 ? 3 : data[9] == 6 ? 4 : 0;
    } else if (type == "IDAT") {
      idat += data;
    }
    pos += 12 + len;
  }
  EXPECT_EQ(channels, 3);
  if (channels != 3) return {};
  const size_t stride = static_cast<size_t>(*w) * 3;
  std::vector<uint8_t> raw((stride + 1) * *h);
  uLongf raw_len = raw.size();
  EXPECT_EQ(uncompress(raw.data(), &raw_len, reinterpret_cast<const Bytef*>(idat.data()), idat.size()), Z_OK);
  std::vector<uint8_t> out(stride * *h);
  for (int y = 0; y < *h; ++y) {
    const uint8_t f = raw[y * (stride + 1)];
    const uint8_t* in = &raw[y * (stride + 1) + 1];
    uint8_t* row = &out[y * stride];
    const uint8_t* up = y ? &out[(y - 1) * stride] : nullptr;
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= 3 ? row[i - 3] : 0, b = up ? up[i] : 0, c = (up && i >= 3) ? up[i - 3] : 0;
      int pred = 0;
      if (f == 1) pred = a;
      if (f == 2) pred = b;
      if (f == 3) pred = (a + b) / 2;
      if (f == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
      }
      row[i] = static_cast<uint8_t>(in[i] + pred);
    }
  }
  return out;
}

// Pixels that are neither white nor grey (r, g, b not all equal).
int ColouredPixels(const std::vector<uint8_t>& px) {
  int n = 0;
  for (size_t i = 0; i + 2 < px.size(); i += 3) {
    if (!(px[i] == px[i + 1] && px[i + 1] == px[i + 2])) ++n;
  }
  return n;
}

struct CmdResult {
  int rc = -1;
  std::string out;
};

CmdResult Ctl(const std::string& args) {
  const std::string cmd = BinaryPath("cli/e2eaffctl") + " " + args + " 2>&1";
  CmdResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::unique_ptr<v1::Affordance::Stub> AffordanceStub(const std::string& address) {
  return v1::Affordance::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

// The serve-only server's batching delay: 400 ms, times the TSan build's time
// scale, so that "a client arrives while another waits in the queue" keeps
// its margin in processes that run ten times slower.
int ServeDelayMs() { return static_cast<int>(400 * TimeScale()); }

// `deadline` is scaled (Scaled()), as the batching delay is.
grpc::Status Query(v1::Affordance::Stub& stub, const v1::QueryRequest& req, v1::QueryResponse* resp,
                   milliseconds deadline = milliseconds(20000)) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(deadline));
  return stub.Query(&ctx, req, resp);
}

v1::QueryRequest RequestOf(const std::vector<float>& xyz, const std::vector<float>& mask = {}) {
  v1::QueryRequest r;
  r.mutable_points()->add_shape(static_cast<int64_t>(xyz.size() / 3));
  r.mutable_points()->add_shape(3);
  for (float v : xyz) r.mutable_points()->add_values(v);
  for (float m : mask) r.add_target_mask(m);
  return r;
}

// A cloud of n points on a box of the given size (deterministic).
std::vector<float> BoxCloud(int n, float sx, float sy, float sz, uint32_t seed) {
  std::vector<float> v;
  uint32_t s = seed * 2654435761u + 1;
  auto u = [&] {
    s = s * 1664525u + 1013904223u;
    return (s >> 8) / 16777216.0f;
  };
  for (int i = 0; i < n; ++i) {
    float p[3] = {(u() - 0.5f) * sx, (u() - 0.5f) * sy, (u() - 0.5f) * sz};
    const int face = i % 3;
    p[face] = (u() < 0.5f ? -0.5f : 0.5f) * (face == 0 ? sx : face == 1 ? sy : sz);
    v.insert(v.end(), p, p + 3);
  }
  return v;
}

bool Serving(ServerHarness& h) {
  return WaitFor(
      [&] {
        v1::StatusResponse s;
        return h.Status(&s);
      },
      seconds(90));
}

std::string WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// A cabinet-like mesh in millimetres, y up, front towards +z: a body box and
// a door plate (group "door") with a handle (group "handle"). With
// `metres_z_up` the same cabinet in metres, z up, front +x (the query frame).
std::string CabinetObjMm(bool metres_z_up = false) {
  std::string s = "# cabinet\n";
  int base = 0;
  auto box = [&](const char* name, float x0, float y0, float z0, float x1, float y1, float z1) {
    s += std::string("o ") + name + "\n";
    const float xs[2] = {x0, x1}, ys[2] = {y0, y1}, zs[2] = {z0, z1};
    for (int i = 0; i < 8; ++i) {
      char line[128];
      const float x = xs[i & 1], y = ys[(i >> 1) & 1], z = zs[(i >> 2) & 1];
      if (metres_z_up) {
        std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", z / 1000.0, x / 1000.0, y / 1000.0);
      } else {
        std::snprintf(line, sizeof line, "v %g %g %g\n", x, y, z);
      }
      s += line;
    }
    const int f[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : f) {
      s += "f " + std::to_string(base + q[0] + 1) + " " + std::to_string(base + q[1] + 1) + " " +
           std::to_string(base + q[2] + 1) + " " + std::to_string(base + q[3] + 1) + "\n";
    }
    base += 8;
  };
  box("body", -300, 0, -250, 300, 800, 250);
  box("door", -290, 10, 250, 290, 790, 270);
  box("handle", 200, 350, 270, 230, 450, 300);
  return s;
}

// A unary call with hand-encoded request bytes (grpc::GenericStub): for the
// health service (no generated C++ client here) and for malformed requests.
grpc::Status RawUnary(const std::string& address, const std::string& method, const std::string& request,
                      std::string* response = nullptr) {
  grpc::GenericStub stub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(10)));
  grpc::Slice slice(request);
  grpc::ByteBuffer req(&slice, 1), resp;
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, method, grpc::StubOptions(), &req, &resp, [&](grpc::Status st) { done.set_value(st); });
  const grpc::Status st = done.get_future().get();
  if (response != nullptr) {
    std::vector<grpc::Slice> slices;
    if (resp.Dump(&slices).ok()) {
      for (const auto& sl : slices) response->append(reinterpret_cast<const char*>(sl.begin()), sl.size());
    }
  }
  return st;
}

// grpc.health.v1.Health/Check for `service`: 1 SERVING, 2 NOT_SERVING, or
// minus the gRPC error code (-5: NOT_FOUND, an unknown service).
int HealthOf(const std::string& address, const std::string& service) {
  std::string req;  // HealthCheckRequest { string service = 1; }
  if (!service.empty()) req = std::string(1, '\x0a') + static_cast<char>(service.size()) + service;
  std::string resp;  // HealthCheckResponse { ServingStatus status = 1; }
  const grpc::Status st = RawUnary(address, "/grpc.health.v1.Health/Check", req, &resp);
  if (!st.ok()) return -static_cast<int>(st.error_code());
  return resp.size() == 2 && resp[0] == '\x08' ? resp[1] : 0;
}

// ---------------------------------------------------------------- fixture

class QueryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    catalogue_ = new std::string(SharedCatalogueDir());
    if (catalogue_->empty()) return;
    train_ = new ServerHarness("query-train");
    nlohmann::json cfg = TinyRunConfig(*catalogue_);
    // 30 ms for company, scaled like the serve server's delay: under TSan the
    // twelve concurrent clients' calls arrive spread over tens of ms.
    cfg["server"]["query"] = {{"max_delay_ms", static_cast<int>(30 * TimeScale())}, {"max_batch_requests", 16}};
    if (!train_->StartServer(cfg) || !Serving(*train_)) return;
    train_ok_ = true;
  }
  static void TearDownTestSuite() {
    delete serve_;
    delete train_;
    delete catalogue_;
  }

  // The serve-only server, started once from a checkpoint of the training server.
  static ServerHarness* ServeServer() {
    if (serve_ != nullptr) return serve_ok_ ? serve_ : nullptr;
    serve_ = new ServerHarness("query-serve");
    CmdResult ck = Ctl("checkpoint --server " + train_->address());
    if (ck.rc != 0) {
      ADD_FAILURE() << ck.out;
      return nullptr;
    }
    const auto at = ck.out.find("checkpoint ");
    const std::string path = ck.out.substr(at + 11, ck.out.find(" (iteration") - at - 11);
    nlohmann::json cfg = TinyRunConfig(*catalogue_);
    // A tiny queue and a long batching delay (set with --set, as an operator
    // would), so overload is easy to provoke.
    if (!serve_->StartServer(cfg, {"--serve", path, "--set",
                                   "server.query.max_delay_ms=" + std::to_string(ServeDelayMs()), "--set",
                                   "server.query.max_batch_requests=64", "--set", "server.query.max_queue=1"}) ||
        !Serving(*serve_)) {
      ADD_FAILURE() << serve_->server_log();
      return nullptr;
    }
    serve_ok_ = true;
    return serve_;
  }

  void SetUp() override {
    ASSERT_FALSE(catalogue_->empty());
    ASSERT_TRUE(train_ok_) << train_->server_log();
  }

  std::string Tmp(const std::string& name) {
    const std::string d = train_->run_dir() + "/" + name;
    fs::create_directories(d);
    return d;
  }

  static std::string* catalogue_;
  static ServerHarness* train_;
  static ServerHarness* serve_;
  static bool train_ok_, serve_ok_;
};

std::string* QueryTest::catalogue_ = nullptr;
ServerHarness* QueryTest::train_ = nullptr;
ServerHarness* QueryTest::serve_ = nullptr;
bool QueryTest::train_ok_ = false;
bool QueryTest::serve_ok_ = false;

// ---------------------------------------------------------------- service

TEST_F(QueryTest, RoundTripOnTheRunsGeneratedObjects) {
  v1::StatusResponse status;
  ASSERT_TRUE(train_->Status(&status));
  ASSERT_EQ(status.objects_size(), 2);
  auto stub = AffordanceStub(train_->address());
  for (const auto& ob : status.objects()) {
    EXPECT_GT(ob.buffer_capacity(), 0) << "status reports the contact buffer size";
    grpc::ClientContext ctx;
    v1::ObjectMapRequest mreq;
    mreq.set_object_id(ob.object_id());
    v1::ObjectMapResponse map;
    ASSERT_TRUE(stub->ObjectMap(&ctx, mreq, &map).ok());
    const int n = static_cast<int>(map.points().shape(0));
    ASSERT_EQ(n, 256);
    ASSERT_EQ(map.scores_size(), n);
    EXPECT_EQ(map.model_version(), status.model_version());
    std::vector<float> xyz(map.points().values().begin(), map.points().values().end());
    std::vector<float> mask(map.target_mask().begin(), map.target_mask().end());
    v1::QueryResponse resp;
    ASSERT_TRUE(Query(*stub, RequestOf(xyz, mask), &resp).ok());
    EXPECT_EQ(resp.task(), v1::TASK_PUSH_DRAWER);
    EXPECT_EQ(resp.model_version(), status.model_version());
    ASSERT_EQ(resp.scores_size(), n);
    int off_part = 0;
    for (int i = 0; i < n; ++i) {
      EXPECT_GE(resp.scores(i), 0.f);
      EXPECT_LE(resp.scores(i), 1.f);
      if (mask[i] == 0.f) {
        EXPECT_EQ(resp.scores(i), 0.f) << "masked-out points score 0";
        ++off_part;
      }
    }
    EXPECT_GT(off_part, 0);
  }
  // Unknown object, wrong task, stale model version.
  grpc::ClientContext ctx;
  v1::ObjectMapRequest mreq;
  mreq.set_object_id("no-such-object");
  v1::ObjectMapResponse map;
  EXPECT_EQ(stub->ObjectMap(&ctx, mreq, &map).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::QueryRequest req = RequestOf(BoxCloud(64, 0.5f, 0.4f, 0.8f, 1));
  req.set_task(v1::TASK_OPEN_DOOR);
  v1::QueryResponse resp;
  EXPECT_EQ(Query(*stub, req, &resp).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  req.set_task(v1::TASK_UNSPECIFIED);
  req.set_model_version(status.model_version() + 7);
  EXPECT_EQ(Query(*stub, req, &resp).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(QueryTest, BadWireInputIsRejectedAndTheServerKeepsServing) {
  auto stub = AffordanceStub(train_->address());
  v1::QueryResponse resp;
  std::vector<float> good = BoxCloud(100, 0.5f, 0.4f, 0.8f, 2);
  std::vector<float> nan = good;
  nan[31] = std::nanf("");
  EXPECT_EQ(Query(*stub, RequestOf(nan), &resp).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::QueryRequest shape = RequestOf(good);
  shape.mutable_points()->set_shape(1, 4);
  EXPECT_EQ(Query(*stub, shape, &resp).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Query(*stub, RequestOf(BoxCloud(8, 1, 1, 1, 3)), &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);  // fewer than 16 points
  EXPECT_EQ(Query(*stub, RequestOf(good, std::vector<float>(99, 1.f)), &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);  // mask size
  EXPECT_EQ(Query(*stub, RequestOf(good, std::vector<float>(100, 0.f)), &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);  // empty part
  EXPECT_EQ(Query(*stub, RequestOf(BoxCloud(16385, 1, 1, 1, 4)), &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);  // above max_query_points
  ASSERT_TRUE(Query(*stub, RequestOf(good), &resp).ok());
  EXPECT_EQ(resp.scores_size(), 100);
}

TEST_F(QueryTest, ConcurrentClientsEachGetTheirOwnAnswer) {
  constexpr int kClients = 12;
  std::vector<v1::QueryRequest> reqs;
  std::vector<v1::QueryResponse> alone(kClients), together(kClients);
  for (int c = 0; c < kClients; ++c) {
    // Different sizes, shapes and point counts (some above object_points).
    reqs.push_back(RequestOf(BoxCloud(200 + 40 * c, 0.3f + 0.05f * c, 0.4f, 0.9f - 0.03f * c, 10 + c)));
    auto stub = AffordanceStub(train_->address());
    ASSERT_TRUE(Query(*stub, reqs[c], &alone[c]).ok());
  }
  std::vector<grpc::Status> st(kClients);
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      auto stub = AffordanceStub(train_->address());
      ready++;
      while (ready < kClients) std::this_thread::yield();
      st[c] = Query(*stub, reqs[c], &together[c]);
    });
  }
  for (auto& t : threads) t.join();
  for (int c = 0; c < kClients; ++c) {
    ASSERT_TRUE(st[c].ok()) << c << ": " << st[c].error_message();
    ASSERT_EQ(together[c].scores_size(), alone[c].scores_size()) << c;
    for (int i = 0; i < alone[c].scores_size(); ++i) {
      ASSERT_NEAR(together[c].scores(i), alone[c].scores(i), 1e-4) << "client " << c << " point " << i;
    }
  }
}

TEST_F(QueryTest, ServeOnlyModeAnswersAndBoundsItsQueue) {
  ServerHarness* s = ServeServer();
  ASSERT_NE(s, nullptr);
  v1::StatusResponse status;
  ASSERT_TRUE(s->Status(&status));
  EXPECT_EQ(status.mode(), "serve");
  EXPECT_EQ(status.workers_size(), 0);
  // No Learner service in serve-only mode.
  {
    auto learner = v1::Learner::NewStub(grpc::CreateChannel(s->address(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext ctx;
    v1::JoinRequest jr;
    jr.set_protocol_version(v1::PROTOCOL_VERSION_1);
    jr.set_max_environments(1);
    v1::JoinResponse resp;
    EXPECT_EQ(learner->Join(&ctx, jr, &resp).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  }
  const v1::QueryRequest req = RequestOf(BoxCloud(300, 0.5f, 0.4f, 0.8f, 5));
  // Same answer as the training server it was checkpointed from.
  v1::QueryResponse from_train, from_serve;
  auto tstub = AffordanceStub(train_->address());
  ASSERT_TRUE(Query(*tstub, req, &from_train).ok());
  auto stub = AffordanceStub(s->address());
  ASSERT_TRUE(Query(*stub, req, &from_serve).ok());
  ASSERT_EQ(from_serve.scores_size(), 300);
  EXPECT_EQ(from_serve.model_version(), from_train.model_version());
  for (int i = 0; i < 300; ++i) ASSERT_NEAR(from_serve.scores(i), from_train.scores(i), 1e-5);
  // Overload: max_queue 1 and a 400 ms batching delay (scaled): of 6 simultaneous
  // queries one waits in the queue, the others are turned away at once.
  constexpr int kClients = 6;
  std::vector<grpc::Status> st(kClients);
  std::vector<double> ms(kClients);
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      auto st_stub = AffordanceStub(s->address());
      v1::QueryResponse r;
      const auto t0 = std::chrono::steady_clock::now();
      st[c] = Query(*st_stub, req, &r);
      ms[c] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    });
  }
  for (auto& t : threads) t.join();
  int ok = 0, exhausted = 0;
  for (int c = 0; c < kClients; ++c) {
    if (st[c].ok()) ++ok;
    if (st[c].error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++exhausted;
      EXPECT_NE(st[c].error_message().find("max_queue"), std::string::npos) << st[c].error_message();
    }
  }
  EXPECT_GE(ok, 1);
  EXPECT_GE(exhausted, 1);
  EXPECT_EQ(ok + exhausted, kClients);
  // A deadline shorter than the batching delay expires.
  v1::QueryResponse r;
  EXPECT_EQ(Query(*stub, req, &r, milliseconds(100)).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  // ... and the server keeps serving (the expired query may hold the one
  // queue place for a moment: the server's copy of the deadline ends a little
  // after the client's).
  grpc::Status last;
  EXPECT_TRUE(WaitFor(
      [&] {
        last = Query(*stub, req, &r);
        return last.ok();
      },
      seconds(10)))
      << last.error_code() << " " << last.error_message();
  EXPECT_EQ(r.scores_size(), 300);
}

TEST_F(QueryTest, BadQueryConfigurationIsRejectedWithTheFieldNamed) {
  const std::string cfg_path = Tmp("bad-config") + "/config.json";
  WriteFile(cfg_path, TinyRunConfig(*catalogue_).dump());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"server.query.max_queue=0", "server.query.max_queue"},
      {"server.query.max_delay_ms=-1", "server.query.max_delay_ms"},
      {"server.query.max_batch_requests=0", "server.query.max_batch_requests"},
      {"server.query.batching=7", "server.query.batching has the wrong type"},
      {"server.query.max_batch=3", "unknown config key 'server.query.max_batch'"}};
  for (const auto& [set, message] : cases) {
    Process p;
    const std::string log = Tmp("bad-config") + "/server.log";
    std::remove(log.c_str());
    ASSERT_TRUE(p.Start({BinaryPath("server/e2eaff-server"), "--config", cfg_path, "--run-dir",
                         Tmp("bad-config") + "/run", "--listen", "127.0.0.1:" + std::to_string(FreePort()), "--set",
                         set},
                        log));
    const int status = p.Wait(seconds(30));
    ASSERT_TRUE(WIFEXITED(status)) << set;
    EXPECT_EQ(WEXITSTATUS(status), 2) << set << ": " << ReadFile(log);
    EXPECT_NE(ReadFile(log).find(message), std::string::npos) << set << ": " << ReadFile(log);
  }
}

// ---------------------------------------------------------------- CLI

TEST_F(QueryTest, QueryAffordanceOnAForeignMesh) {
  const std::string dir = Tmp("cli-cabinet");
  const std::string mesh = WriteFile(dir + "/cabinet.obj", CabinetObjMm());
  const std::string prefix = dir + "/out";
  CmdResult r = Ctl("query-affordance " + mesh + " --server " + train_->address() +
                    " --points 512 --part door --units mm --up y --front z --panel-px 200 --out " + prefix);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("512 points"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("model version"), std::string::npos) << r.out;
  // PLY: 512 points in the mesh's own (mm, y-up) coordinates, score + mask.
  auto ply = geometry::ReadPlyFile(prefix + ".ply");
  ASSERT_TRUE(ply.ok()) << ply.status();
  ASSERT_EQ(ply->points.size(), 512u);
  ASSERT_EQ(ply->colors.size(), 512u);
  ASSERT_EQ(ply->float_properties.size(), 1u);
  EXPECT_EQ(ply->float_properties[0].name, "score");
  ASSERT_EQ(ply->uchar_properties.size(), 1u);
  EXPECT_EQ(ply->uchar_properties[0].name, "mask");
  int on = 0;
  for (size_t i = 0; i < 512; ++i) {
    const auto& p = ply->points[i];
    EXPECT_TRUE(p.x() >= -300.5f && p.x() <= 300.5f && p.y() >= -0.5f && p.y() <= 800.5f && p.z() >= -250.5f &&
                p.z() <= 300.5f)
        << p.transpose();
    const float s = ply->float_properties[0].values[i];
    EXPECT_TRUE(s >= 0.f && s <= 1.f);
    const bool m = ply->uchar_properties[0].values[i] != 0;
    on += m;
    if (m) {
      EXPECT_GE(p.z(), 249.5f) << "door points lie on the door plate";
      EXPECT_LE(p.z(), 270.5f);
    } else {
      EXPECT_EQ(s, 0.f);
    }
  }
  EXPECT_GT(on, 20);
  EXPECT_LT(on, 500);
  // JSON.
  auto j = nlohmann::json::parse(ReadFile(prefix + ".json"), nullptr, false);
  ASSERT_FALSE(j.is_discarded());
  EXPECT_EQ(j["task"], "push_drawer");
  EXPECT_EQ(j["points"].size(), 512u);
  EXPECT_EQ(j["scores"].size(), 512u);
  EXPECT_EQ(j["part"], "door");
  v1::StatusResponse status;
  ASSERT_TRUE(train_->Status(&status));
  EXPECT_EQ(j["model_version"].get<int64_t>(), status.model_version());
  for (int i = 0; i < 512; ++i) {
    EXPECT_NEAR(j["points"][i][0].get<double>(), ply->points[i].x(), 1e-3);
    EXPECT_NEAR(j["scores"][i].get<double>(), ply->float_properties[0].values[i], 1e-6);
  }
  // PNG: 4 views of 200 px + colour scale margin, with coloured (map) pixels.
  int w = 0, h = 0;
  const std::vector<uint8_t> px = DecodePng(ReadFile(prefix + ".png"), &w, &h);
  EXPECT_EQ(w, 4 * 200 + 90);
  EXPECT_EQ(h, 200 + 40);
  EXPECT_GT(ColouredPixels(px), 500);
  // The same cabinet in metres, z up, front +x: the same map (the query frame
  // is the same up to rounding).
  const std::string metres = WriteFile(dir + "/cabinet-m.obj", CabinetObjMm(true));
  r = Ctl("query-affordance " + metres + " --server " + train_->address() + " --points 512 --part door --out " + dir +
          "/metres");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto jm = nlohmann::json::parse(ReadFile(dir + "/metres.json"), nullptr, false);
  ASSERT_FALSE(jm.is_discarded());
  EXPECT_NEAR(jm["part_points"].get<double>(), j["part_points"].get<double>(), 0.05 * on);
  // Same samples: point i of the metre file is point i of the mm file mapped
  // (x, y, z)_m = (z, x, y)_mm / 1000 (FPS ties may differ after rounding).
  int same = 0;
  for (int i = 0; i < 512; ++i) {
    const auto& pm = jm["points"][i];
    const auto& pmm = j["points"][i];
    const double d = std::abs(pm[0].get<double>() - pmm[2].get<double>() / 1000) +
                     std::abs(pm[1].get<double>() - pmm[0].get<double>() / 1000) +
                     std::abs(pm[2].get<double>() - pmm[1].get<double>() / 1000);
    same += d < 1e-4;
  }
  EXPECT_GT(same, 450);
  // (The untrained CP's scores are nearly constant, ~1e-4 spread, so only a
  // coarse check of the scores themselves.)
  EXPECT_NEAR(jm["summary"]["mean_score_on_part"].get<double>(), j["summary"]["mean_score_on_part"].get<double>(),
              1e-3);
  // The default whole-mesh part, a transform, and inch units work too.
  r = Ctl("query-affordance " + mesh + " --server " + train_->address() +
          " --points 256 --units in --up y --front z --transform '1 0 0 0 0 1 0 0 0 0 1 2.5 0 0 0 1' --out " + dir +
          "/whole");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("the whole mesh"), std::string::npos) << r.out;
  auto whole = geometry::ReadPlyFile(dir + "/whole.ply");
  ASSERT_TRUE(whole.ok());
  EXPECT_EQ(whole->points.size(), 256u);
  for (uint8_t m : whole->uchar_properties[0].values) EXPECT_EQ(m, 1);
}

// The cabinet of CabinetObjMm (metres, z up, front +x) as an ASCII STL, one
// solid, and its front half-space points as a PCD scan with `nans` pixels
// without depth (ascii or binary body).
std::string CabinetStl() {
  auto model = geometry::ParseObj(CabinetObjMm(true), "cabinet");
  std::string stl = "solid cabinet\n";
  for (const auto& g : model->groups) {
    for (const auto& t : g.mesh.triangles) {
      stl += " facet normal 0 0 0\n  outer loop\n";
      for (int k = 0; k < 3; ++k) {
        const auto& v = g.mesh.vertices[t[k]];
        stl += "   vertex " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " + std::to_string(v.z()) + "\n";
      }
      stl += "  endloop\n endfacet\n";
    }
  }
  return stl + "endsolid cabinet\n";
}

std::string ScanPcd(int n, int nans, bool binary) {
  std::string h = "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH " +
                  std::to_string(n + nans) + "\nHEIGHT 1\nPOINTS " + std::to_string(n + nans) + "\nDATA " +
                  (binary ? "binary" : "ascii") + "\n";
  for (int i = 0; i < n + nans; ++i) {
    float p[3] = {0.3f, -0.3f + 0.6f * static_cast<float>((i * 37) % 101) / 100.f,
                  0.8f * static_cast<float>((i * 11) % 97) / 96.f};
    if (i >= n) p[0] = p[1] = p[2] = std::nanf("");
    const uint32_t rgb = 0x808080;
    if (binary) {
      h.append(reinterpret_cast<const char*>(p), 12);
      h.append(reinterpret_cast<const char*>(&rgb), 4);
    } else {
      char line[96];
      std::snprintf(line, sizeof line, "%.9g %.9g %.9g 8421504\n", p[0], p[1], p[2]);  // exact floats
      h += i >= n ? std::string("nan nan nan 8421504\n") : std::string(line);
    }
  }
  return h;
}

TEST_F(QueryTest, QueryAffordanceFromOtherFormatsAndViews) {
  const std::string dir = Tmp("cli-formats");
  const std::string srv = " --server " + train_->address();
  const std::string stl = WriteFile(dir + "/cabinet.stl", CabinetStl());
  // A mesh through assimp, the whole surface: as the OBJ of the same cabinet.
  CmdResult r = Ctl("query-affordance " + stl + srv + " --points 256 --out " + dir + "/stl");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("(mesh)"), std::string::npos) << r.out;
  auto j = nlohmann::json::parse(ReadFile(dir + "/stl.json"), nullptr, false);
  ASSERT_FALSE(j.is_discarded());
  EXPECT_EQ(j["input"], "mesh");
  EXPECT_EQ(j["points"].size(), 256u);
  // --view from a camera in front: only points facing it (none on the back, x < 0).
  r = Ctl("query-affordance " + stl + srv + " --points 256 --view 3,0,0.4 --out " + dir + "/cam");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto jc = nlohmann::json::parse(ReadFile(dir + "/cam.json"), nullptr, false);
  double min_x_cam = 1e9, min_x_all = 1e9;
  for (const auto& p : jc["points"]) min_x_cam = std::min(min_x_cam, p[0].get<double>());
  for (const auto& p : j["points"]) min_x_all = std::min(min_x_all, p[0].get<double>());
  EXPECT_LT(min_x_all, -0.2) << "the whole surface reaches the back";
  EXPECT_GT(min_x_cam, 0.0) << "a camera in front sees no back";
  r = Ctl("query-affordance " + stl + srv + " --points 256 --view front --out " + dir + "/front");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("view front"), std::string::npos) << r.out;
  // Point clouds: ascii and binary PCD give the same points; NaN pixels are dropped.
  r = Ctl("query-affordance " + WriteFile(dir + "/scan.pcd", ScanPcd(400, 30, false)) + srv +
          " --points 300 --out " + dir + "/pcd");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("(point cloud)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("dropped 30 points"), std::string::npos) << r.out;
  r = Ctl("query-affordance " + WriteFile(dir + "/scanb.pcd", ScanPcd(400, 30, true)) + srv +
          " --points 300 --out " + dir + "/pcdb");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto ja = nlohmann::json::parse(ReadFile(dir + "/pcd.json"), nullptr, false);
  auto jb = nlohmann::json::parse(ReadFile(dir + "/pcdb.json"), nullptr, false);
  ASSERT_EQ(ja["points"].size(), 300u);
  ASSERT_EQ(jb["points"].size(), 300u);
  for (int i = 0; i < 300; ++i) EXPECT_NEAR(ja["points"][i][1].get<double>(), jb["points"][i][1].get<double>(), 1e-5);
  // A cloud smaller than --points is sent whole.
  r = Ctl("query-affordance " + WriteFile(dir + "/small.pcd", ScanPcd(40, 0, false)) + srv + " --out " + dir + "/small");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("40 points"), std::string::npos) << r.out;
  // Errors, each naming the problem.
  struct Case {
    std::string args;
    int rc;
    std::string message;
  };
  const std::vector<Case> cases = {
      {dir + "/scan.pcd --view front", 1, "applies to meshes"},
      {dir + "/scan.pcd --part door", 1, "point cloud"},
      {stl + " --view 1,2", 2, "neither 'front' nor"},
      {WriteFile(dir + "/garbage.stl", "not a mesh at all"), 1, "assimp"},
      {WriteFile(dir + "/few.pcd", ScanPcd(10, 5, false)), 1, "at least 16"},
      {WriteFile(dir + "/zipped.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA binary_compressed\n"), 1,
       "binary_compressed"},
  };
  for (const Case& c : cases) {
    r = Ctl("query-affordance " + c.args + srv + " --out " + dir + "/e");
    EXPECT_EQ(r.rc, c.rc) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << ": " << r.out;
  }
}

// The same cabinet as a glTF 2 file with an embedded (base64) buffer: one
// mesh, float positions, uint32 indices; the coordinates as CabinetObjMm's
// metre version (glTF's own y-up convention is not applied by the importer).
std::string Base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += k[(v >> s) & 63];
  }
  if (i < in.size()) {
    uint32_t v = uint8_t(in[i]) << 16;
    if (i + 1 < in.size()) v |= uint8_t(in[i + 1]) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string CabinetGltf() {
  auto model = geometry::ParseObj(CabinetObjMm(true), "cabinet");
  geometry::TriangleMesh m = model->Merged();
  std::string pos, idx;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = -lo;
  for (const auto& v : m.vertices) {
    const Eigen::Vector3f f = v.cast<float>();
    lo = lo.cwiseMin(f);
    hi = hi.cwiseMax(f);
    pos.append(reinterpret_cast<const char*>(f.data()), 12);
  }
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = static_cast<uint32_t>(t[k]);
      idx.append(reinterpret_cast<const char*>(&i), 4);
    }
  nlohmann::json g = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "cabinet"}}}},
      {"meshes", {{{"name", "cabinet"}, {"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
      {"buffers", {{{"byteLength", pos.size() + idx.size()},
                    {"uri", "data:application/octet-stream;base64," + Base64(pos + idx)}}}},
      {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", pos.size()}, {"target", 34962}},
                       {{"buffer", 0}, {"byteOffset", pos.size()}, {"byteLength", idx.size()}, {"target", 34963}}}},
      {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", m.vertices.size()}, {"type", "VEC3"},
                      {"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}},
                     {{"bufferView", 1}, {"componentType", 5125}, {"count", 3 * m.triangles.size()},
                      {"type", "SCALAR"}}}},
  };
  return g.dump();
}

// Every point of `a` has a point of `b` within `tol_m` whose score differs by
// at most `tol_score`; returns how many do not.
int Unmatched(const nlohmann::json& a, const nlohmann::json& b, double tol_m, double tol_score) {
  int bad = 0;
  for (size_t i = 0; i < a["points"].size(); ++i) {
    double best = 1e9;
    size_t bj = 0;
    for (size_t j = 0; j < b["points"].size(); ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += std::pow(a["points"][i][k].get<double>() - b["points"][j][k].get<double>(), 2);
      if (d < best) { best = d; bj = j; }
    }
    if (std::sqrt(best) > tol_m ||
        std::abs(a["scores"][i].get<double>() - b["scores"][bj].get<double>()) > tol_score) {
      ++bad;
    }
  }
  return bad;
}

TEST_F(QueryTest, TheSameObjectInEveryFormatGivesTheSameMap) {
  const std::string dir = Tmp("cli-same");
  const std::string srv = " --server " + train_->address();
  auto query = [&](const std::string& input, const std::string& name) {
    CmdResult r = Ctl("query-affordance " + input + srv + " --points 256 --seed 3 --out " + dir + "/" + name);
    EXPECT_EQ(r.rc, 0) << name << ": " << r.out;
    return nlohmann::json::parse(ReadFile(dir + "/" + name + ".json"), nullptr, false);
  };
  const nlohmann::json obj = query(WriteFile(dir + "/cabinet.obj", CabinetObjMm(true)), "obj");
  const nlohmann::json stl = query(WriteFile(dir + "/cabinet.stl", CabinetStl()), "stl");
  const nlohmann::json gltf = query(WriteFile(dir + "/cabinet.gltf", CabinetGltf()), "gltf");
  ASSERT_FALSE(obj.is_discarded() || stl.is_discarded() || gltf.is_discarded());
  // Sampling differs between readers (vertex welding, triangle order), so
  // the maps are compared point by point within 4 cm and 0.1 in score.
  EXPECT_LE(Unmatched(stl, obj, 0.04, 0.1), 8) << "STL vs OBJ";
  EXPECT_LE(Unmatched(gltf, obj, 0.04, 0.1), 8) << "glTF vs OBJ";
  EXPECT_NEAR(stl["summary"]["mean_score_on_part"].get<double>(), obj["summary"]["mean_score_on_part"].get<double>(), 0.05);
  EXPECT_NEAR(gltf["summary"]["mean_score_on_part"].get<double>(), obj["summary"]["mean_score_on_part"].get<double>(), 0.05);
  // The OBJ's own sampled points as a PLY point cloud: the same points, so
  // the same scores.
  std::string ply = "ply\nformat ascii 1.0\nelement vertex 256\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  for (const auto& p : obj["points"]) {
    char line[96];
    std::snprintf(line, sizeof line, "%.9g %.9g %.9g\n", p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
    ply += line;
  }
  const nlohmann::json cloud = query(WriteFile(dir + "/cloud.ply", ply), "cloud");
  ASSERT_FALSE(cloud.is_discarded());
  EXPECT_EQ(cloud["input"], "point cloud");
  EXPECT_EQ(Unmatched(cloud, obj, 1e-5, 1e-4), 0) << "PLY cloud of the OBJ's points vs the OBJ";
  // Clear errors: an empty glTF, a binary STL whose header counts more
  // triangles than it holds, a PCD of nothing but NaN pixels.
  std::string bin_stl(80, ' ');
  const uint32_t claimed = 100;
  bin_stl.append(reinterpret_cast<const char*>(&claimed), 4);
  bin_stl.append(std::string(2 * 50, '\0'));
  struct Case {
    std::string file, message;
  };
  const std::vector<Case> cases = {
      {WriteFile(dir + "/empty.gltf", R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}]})"),
       "empty.gltf"},
      {WriteFile(dir + "/short.stl", bin_stl), "short.stl"},
      {WriteFile(dir + "/nan.pcd", ScanPcd(0, 40, false)), "0 points with a finite position"},
  };
  for (const Case& c : cases) {
    CmdResult r = Ctl("query-affordance " + c.file + srv + " --out " + dir + "/e");
    EXPECT_EQ(r.rc, 1) << c.file << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.file << ": " << r.out;
    EXPECT_EQ(r.out.find("Segmentation"), std::string::npos) << c.file;
  }
}

TEST_F(QueryTest, QueryAffordanceBadInputFailsClearly) {
  const std::string dir = Tmp("cli-bad");
  const std::string srv = " --server " + train_->address();
  const std::string cube = WriteFile(dir + "/cube.obj", CabinetObjMm());
  struct Case {
    std::string name, args;
    int rc;
    std::string message;
  };
  std::string enormous = "o big\n";
  while (enormous.size() < (3u << 20)) enormous += "v 0.123456 0.654321 0.111111\n";
  enormous += "f 1 2 3\n";
  const std::vector<Case> cases = {
      {"missing", dir + "/nope.obj", 1, "does not exist"},
      {"empty", WriteFile(dir + "/empty.obj", ""), 1, "empty"},
      {"malformed", WriteFile(dir + "/bad.obj", "v 1 2\nf 1 2 3\n"), 1, "bad.obj:1"},
      {"points only", WriteFile(dir + "/points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1 2 3\n"), 1, "no faces"},
      {"lines only", WriteFile(dir + "/lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n"), 1, "no faces"},
      {"enormous", WriteFile(dir + "/big.obj", enormous) + " --max-mesh-mb 2", 1, "max-mesh-mb"},
      {"nan", WriteFile(dir + "/nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), 1, "nan.obj:2"},
      {"zero area", WriteFile(dir + "/flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n"), 1, "degenerate"},
      {"unknown task", cube + " --task fly_away", 2, "fly_away"},
      {"unknown group", cube + " --part lid", 1, "body, door, handle"},
      {"too many points", cube + " --points 100000", 2, "16384"},
      {"bad units", cube + " --units furlong", 2, "furlong"},
      {"bad axes", cube + " --up y --front y", 2, "perpendicular"},
      {"bad transform", cube + " --transform '1 2 3'", 2, "16 numbers"},
  };
  for (const Case& c : cases) {
    CmdResult r = Ctl("query-affordance " + c.args + srv + " --out " + dir + "/o");
    EXPECT_EQ(r.rc, c.rc) << c.name << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.name << ": " << r.out;
    EXPECT_EQ(r.out.find("Segmentation"), std::string::npos) << c.name;
  }
  // A server that is not there.
  CmdResult r = Ctl("query-affordance " + cube + " --server 127.0.0.1:1 --timeout 2 --out " + dir + "/o");
  EXPECT_EQ(r.rc, 1) << r.out;
  // The server keeps serving.
  r = Ctl("query-affordance " + cube + srv + " --points 64 --out " + dir + "/ok");
  EXPECT_EQ(r.rc, 0) << r.out;
  v1::StatusResponse s;
  EXPECT_TRUE(train_->Status(&s));
}

TEST_F(QueryTest, StatusRenderAndPlot) {
  // status --json: model version and per-object buffer fill.
  CmdResult r = Ctl("status --json --server " + train_->address());
  ASSERT_EQ(r.rc, 0) << r.out;
  auto j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_TRUE(j.contains("model_version"));
  ASSERT_EQ(j["objects"].size(), 2u);
  EXPECT_TRUE(j["objects"][0].contains("buffer_fill"));
  EXPECT_GT(j["objects"][0]["buffer_capacity"].get<int>(), 0);
  r = Ctl("status --server " + train_->address());
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("buffer 0/"), std::string::npos) << r.out;
  // dataset render: target part row + current map row.
  const std::string object = j["objects"][0]["id"];
  const std::string dir = Tmp("render");
  r = Ctl("dataset render " + object + " --panel-px 160 --png " + dir + "/obj.png --server " + train_->address());
  ASSERT_EQ(r.rc, 0) << r.out;
  int w = 0, h = 0;
  std::vector<uint8_t> px = DecodePng(ReadFile(dir + "/obj.png"), &w, &h);
  EXPECT_EQ(w, 4 * 160 + 90);
  EXPECT_EQ(h, 2 * (160 + 40));
  EXPECT_GT(ColouredPixels(px), 200);
  r = Ctl("dataset render no-such-object --png " + dir + "/x.png --server " + train_->address());
  EXPECT_EQ(r.rc, 1) << r.out;
  // plot: metrics rows written here in the server's format, plus a torn last line.
  const std::string run = Tmp("plot-run");
  {
    std::ofstream m(run + "/metrics.jsonl");
    for (int it = 1; it <= 6; ++it) {
      nlohmann::json row = {{"iteration", it},          {"env_steps", it * 1000},
                            {"mean_success_train", 0.1 * it}, {"mean_reward", -0.5 + 0.1 * it},
                            {"policy_loss", 0.02},      {"value_loss", 1.0 / it},
                            {"cp_loss", it % 2 ? 0.0 : 0.01}, {"entropy", 1.5}};
      m << row.dump() << "\n";
    }
    m << "{\"iteration\": 7, \"env_st";
  }
  r = Ctl("plot " + run + " --png " + run + "/curves.png");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("6 iterations"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1 unreadable"), std::string::npos) << r.out;
  px = DecodePng(ReadFile(run + "/curves.png"), &w, &h);
  EXPECT_EQ(w, 900);
  EXPECT_EQ(h, 3 * 360);
  EXPECT_GT(ColouredPixels(px), 300);
  r = Ctl("plot " + dir + " --png " + dir + "/none.png");
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("metrics.jsonl"), std::string::npos) << r.out;
}

// ---------------------------------------------------------------- issue 17

TEST_F(QueryTest, CancelledQueriesLeaveTheQueueAndDoNotCountAgainstItsBound) {
  ServerHarness* s = ServeServer();  // max_queue 1, 400 ms batching delay (all times scaled)
  ASSERT_NE(s, nullptr);
  auto stub = AffordanceStub(s->address());
  const v1::QueryRequest req = RequestOf(BoxCloud(200, 0.5f, 0.4f, 0.8f, 21));
  for (int round = 0; round < 3; ++round) {
    // A client gives up 100 ms into the 400 ms delay, holding the only place.
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(20)));
    v1::QueryResponse abandoned;
    grpc::Status abandoned_st;
    std::thread t([&] { abandoned_st = stub->Query(&ctx, req, &abandoned); });
    std::this_thread::sleep_for(Scaled(milliseconds(100)));
    ctx.TryCancel();
    t.join();
    EXPECT_EQ(abandoned_st.error_code(), grpc::StatusCode::CANCELLED);
    std::this_thread::sleep_for(Scaled(milliseconds(60)));  // the RST_STREAM reaches the server
    // The place is free again at once: a live query is queued (not
    // RESOURCE_EXHAUSTED behind the abandoned one) and answered.
    v1::QueryResponse r;
    const grpc::Status st = Query(*stub, req, &r);
    ASSERT_TRUE(st.ok()) << "round " << round << ": " << st.error_code() << " " << st.error_message();
    EXPECT_EQ(r.scores_size(), 200);
  }
}

TEST_F(QueryTest, LongIdsAreCutInErrorMessages) {
  auto stub = AffordanceStub(train_->address());
  grpc::ClientContext ctx;
  v1::ObjectMapRequest mreq;
  mreq.set_object_id(std::string(100 * 1024, 'x'));
  v1::ObjectMapResponse map;
  const grpc::Status st = stub->ObjectMap(&ctx, mreq, &map);
  // Uncut, the 100 KB message exceeds the client's metadata limit and the
  // client reports RESOURCE_EXHAUSTED "received initial metadata size exceeds limit".
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message().substr(0, 200);
  EXPECT_LT(st.error_message().size(), 200u) << st.error_message().substr(0, 200);
  EXPECT_NE(st.error_message().find("xxxx... (102400 bytes)"), std::string::npos) << st.error_message().substr(0, 200);
}

TEST_F(QueryTest, WrongAndHugeBearerTokensAreRefusedReadably) {
  ServerHarness h("huge-token");
  h.token_file = h.run_dir() + "/token";
  std::ofstream(h.token_file) << "s3cret-token\n";
  ASSERT_TRUE(h.StartServer(TinyRunConfig(*catalogue_)) && Serving(h)) << h.server_log();
  auto stub = v1::Admin::NewStub(grpc::CreateChannel(h.address(), grpc::InsecureChannelCredentials()));
  auto status_with = [&](const std::string& token) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(10)));
    rpc::AttachToken(ctx, token);
    v1::StatusResponse resp;
    return stub->Status(&ctx, v1::StatusRequest(), &resp);
  };
  // The token check never echoes the token.
  for (size_t size : {size_t{100}, size_t{4096}}) {
    const grpc::Status st = status_with(std::string(size, 't'));
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED) << size;
    EXPECT_EQ(st.error_message(), "invalid bearer token") << size;
  }
  // Above gRPC's metadata limit (8 KiB by default) gRPC refuses the call
  // before our code sees it: RESOURCE_EXHAUSTED with gRPC's own short message
  // (documented in docs/ARCHITECTURE.md, "Security").
  const grpc::Status st = status_with(std::string(64 * 1024, 't'));
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message().substr(0, 300);
  EXPECT_NE(st.error_message().find("metadata size exceeds limit"), std::string::npos);
  EXPECT_LT(st.error_message().size(), 300u);
  // (WaitFor: gRPC may close the connection that carried the refused call;
  // the next call reconnects.)
  v1::StatusResponse resp;
  EXPECT_TRUE(WaitFor([&] { return h.Status(&resp); }, seconds(10))) << "the right token still works";
}

// Enable once server/rollout_hub.cc cuts the worker_id it echoes with
// rpc::EchoForError (that file belongs to the training-schedule rewrite).
TEST_F(QueryTest, LongWorkerIdsAreCutInRolloutErrors) {
  auto learner = v1::Learner::NewStub(grpc::CreateChannel(train_->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(10)));
  auto stream = learner->Rollout(&ctx);
  v1::WorkerMessage m;
  m.set_worker_id(std::string(100 * 1024, 'w'));
  stream->Write(m);
  stream->WritesDone();
  v1::ServerMessage reply;
  while (stream->Read(&reply)) {
  }
  const grpc::Status st = stream->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message().substr(0, 200);
  EXPECT_LT(st.error_message().size(), 200u);
}

// A Rollout stream whose first message is missing (or does not parse: the
// same failed first Read) is refused with a status that says so; it used to
// end with OK and no message, so a worker could not tell it was refused.
TEST_F(QueryTest, RolloutWithoutAValidFirstMessageIsRefused) {
  auto learner = v1::Learner::NewStub(grpc::CreateChannel(train_->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(10)));
  auto stream = learner->Rollout(&ctx);
  stream->WritesDone();
  v1::ServerMessage reply;
  EXPECT_FALSE(stream->Read(&reply));
  const grpc::Status st = stream->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("first message"), std::string::npos) << st.error_message();
}

TEST_F(QueryTest, BadEnumValuesAndCoordinatesAreNamed) {
  auto stub = AffordanceStub(train_->address());
  v1::QueryResponse resp;
  for (int task : {99, -1}) {
    v1::QueryRequest req = RequestOf(BoxCloud(64, 0.5f, 0.4f, 0.8f, 22));
    req.set_task(static_cast<v1::Task>(task));
    const grpc::Status st = Query(*stub, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << task;
    EXPECT_NE(st.error_message().find("task = " + std::to_string(task) + " is not a value of e2eaff.v1.Task"),
              std::string::npos)
        << st.error_message();
    EXPECT_EQ(st.error_message().find("unspecified"), std::string::npos) << st.error_message();
  }
  std::vector<float> far = BoxCloud(64, 0.5f, 0.4f, 0.8f, 23);
  far[10] = 1e6f;
  grpc::Status st = Query(*stub, RequestOf(far), &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("points.values[10] = 1e+06 m is out of range"), std::string::npos)
      << st.error_message();
  EXPECT_NE(st.error_message().find("[-10000, 10000] m"), std::string::npos) << st.error_message();
  EXPECT_EQ(st.error_message().find("finite"), std::string::npos) << st.error_message();
  std::vector<float> nan = BoxCloud(64, 0.5f, 0.4f, 0.8f, 24);
  nan[5] = std::nanf("");
  st = Query(*stub, RequestOf(nan), &resp);
  EXPECT_NE(st.error_message().find("points.values[5] = nan is not a finite coordinate"), std::string::npos)
      << st.error_message();
  // Bytes that are not a QueryRequest are refused by gRPC's generated
  // handler before any of our code runs (grpc 1.51 GenericDeserialize:
  // INTERNAL with the message's InitializationErrorString, empty in proto3);
  // documented in docs/QUERIES.md. The server keeps serving.
  st = RawUnary(train_->address(), "/e2eaff.v1.Affordance/Query", std::string("\x0f\xff\xff", 3));
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INTERNAL) << st.error_message();
  ASSERT_TRUE(Query(*stub, RequestOf(BoxCloud(64, 0.5f, 0.4f, 0.8f, 25)), &resp).ok());
}

TEST_F(QueryTest, HealthIsServedPerService) {
  for (const char* svc : {"", "e2eaff.v1.Affordance", "e2eaff.v1.Learner", "e2eaff.v1.Admin"}) {
    EXPECT_EQ(HealthOf(train_->address(), svc), 1) << "training server, service '" << svc << "'";
  }
  EXPECT_EQ(HealthOf(train_->address(), "e2eaff.v1.NoSuchService"), -static_cast<int>(grpc::StatusCode::NOT_FOUND));
  ServerHarness* s = ServeServer();
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(HealthOf(s->address(), ""), 1);
  EXPECT_EQ(HealthOf(s->address(), "e2eaff.v1.Affordance"), 1);
  EXPECT_EQ(HealthOf(s->address(), "e2eaff.v1.Admin"), 1);
  EXPECT_EQ(HealthOf(s->address(), "e2eaff.v1.Learner"), 2) << "serve-only mode trains nothing";
}

// Admin.Shutdown on a training server (no workers: it waits for them).
bool ShutdownServer(ServerHarness& h, bool checkpoint, int* exit_status) {
  auto stub = v1::Admin::NewStub(grpc::CreateChannel(h.address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + Scaled(seconds(10)));
  v1::ShutdownRequest req;
  req.set_checkpoint(checkpoint);
  v1::ShutdownResponse resp;
  if (!stub->Shutdown(&ctx, req, &resp).ok()) return false;
  *exit_status = h.server().Wait(seconds(60));
  return true;
}

TEST_F(QueryTest, ShutdownWithoutCheckpointWritesNoneAndServeNeedsOnlyTheCheckpoint) {
  const nlohmann::json cfg = TinyRunConfig(*catalogue_);
  int status = -1;
  {
    ServerHarness h("shutdown-no-checkpoint");
    ASSERT_TRUE(h.StartServer(cfg) && Serving(h)) << h.server_log();
    ASSERT_TRUE(ShutdownServer(h, false, &status));
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << h.server_log();
    EXPECT_FALSE(fs::exists(h.run_dir() + "/checkpoints") && !fs::is_empty(h.run_dir() + "/checkpoints"))
        << h.server_log();
    EXPECT_NE(h.server_log().find("no final checkpoint"), std::string::npos) << h.server_log();
  }
  ServerHarness h("shutdown-checkpoint");
  ASSERT_TRUE(h.StartServer(cfg) && Serving(h)) << h.server_log();
  ASSERT_TRUE(ShutdownServer(h, true, &status));
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << h.server_log();
  const std::string ckpt = h.run_dir() + "/checkpoints/ckpt-0000000000.e2ck";
  ASSERT_TRUE(fs::exists(ckpt)) << h.server_log();
  // `e2eaff-server --serve CHECKPOINT`, as the README gives it: the learner
  // configuration comes from the checkpoint, the catalogue and clouds from
  // the run's config.json beside checkpoints/.
  {
    Process serve;
    const int port = FreePort();
    const std::string log = h.run_dir() + "/serve.log";
    ASSERT_TRUE(serve.Start({BinaryPath("server/e2eaff-server"), "--serve", ckpt, "--listen",
                             "127.0.0.1:" + std::to_string(port), "--run-dir", h.run_dir() + "/serve"},
                            log));
    const std::string address = "127.0.0.1:" + std::to_string(port);
    v1::QueryResponse r;
    // A fresh channel per try: one channel would back off (1 s, 1.6 s, ...)
    // between connection attempts while the server starts.
    grpc::Status qs;
    WaitFor(
        [&] {
          qs = Query(*AffordanceStub(address), RequestOf(BoxCloud(100, 0.5f, 0.4f, 0.8f, 26)), &r);
          return qs.ok() || !serve.Running();
        },
        seconds(90));
    ASSERT_TRUE(qs.ok()) << qs.error_message() << "\n" << ReadFile(log);
    EXPECT_EQ(r.scores_size(), 100);
    EXPECT_NE(ReadFile(log).find("run configuration from " + h.run_dir() + "/config.json"), std::string::npos)
        << ReadFile(log);
    serve.Signal(SIGTERM);
    status = serve.Wait(seconds(30));
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadFile(log);
    EXPECT_EQ(fs::exists(h.run_dir() + "/checkpoints/ckpt-0000000000.e2ck") ? 1 : 0, 1);
  }
  // Moved away from its run directory and without --config: a clear error.
  // (Two levels below a folder without config.json.)
  const std::string moved = Tmp("moved/elsewhere") + "/ckpt.e2ck";
  fs::copy_file(ckpt, moved, fs::copy_options::overwrite_existing);
  Process serve;
  const std::string log = Tmp("moved") + "/serve.log";
  ASSERT_TRUE(serve.Start({BinaryPath("server/e2eaff-server"), "--serve", moved, "--listen",
                           "127.0.0.1:" + std::to_string(FreePort()), "--run-dir", Tmp("moved") + "/run"},
                          log));
  status = serve.Wait(seconds(30));
  ASSERT_TRUE(WIFEXITED(status)) << ReadFile(log);
  EXPECT_EQ(WEXITSTATUS(status), 2) << ReadFile(log);
  EXPECT_NE(ReadFile(log).find("give the training run's configuration with --config RUN/config.json"),
            std::string::npos)
      << ReadFile(log);
}

TEST_F(QueryTest, BatchingShowsInTheServerLog) {
  // Runs last (gtest keeps declaration order): stop the servers and read the
  // batch counters they print on the way out.
  train_->KillServer(SIGTERM);
  const std::string log = train_->server_log();
  const auto at = log.find("[server] queries: ");
  ASSERT_NE(at, std::string::npos) << log;
  int answered = 0, failed = 0, batches = 0, largest = 0;
  ASSERT_EQ(std::sscanf(log.c_str() + at, "[server] queries: %d answered and %d failed in %d batches (largest %d)",
                        &answered, &failed, &batches, &largest),
            4);
  EXPECT_GT(answered, 12);
  EXPECT_GT(largest, 1) << "concurrent queries were batched";
  // Every query taken from the queue is answered or failed; batching means
  // fewer batches than queries. (Not `batches < answered`: the earlier tests'
  // stale-version and bad-input queries fail inside batches of their own,
  // and under TSan few of the rest share one.)
  EXPECT_LT(batches, answered + failed);
  train_ok_ = false;
}

}  // namespace
}  // namespace e2eaff::testing
