// Security and bad-input tests against the real server process: bearer
// token, TLS with a certificate generated here, and malformed worker
// messages that must be rejected with the field named while training goes on.
#include <signal.h>

#include <chrono>
#include <cmath>
#include <fstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "e2eaff/v1/learner.grpc.pb.h"
#include "rpc/credentials.h"
#include "tests/integration/server_harness.h"

namespace e2eaff::testing {
namespace {

using std::chrono::seconds;

std::unique_ptr<v1::Learner::Stub> LearnerStub(const std::string& address) {
  return v1::Learner::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

bool WaitForServing(ServerHarness& h) {
  return WaitFor(
      [&] {
        v1::StatusResponse s;
        return h.Status(&s);
      },
      seconds(60));
}

TEST(Security, LearnerAndAdminCallsNeedTheToken) {
  const std::string catalogue = SharedCatalogueDir();
  ASSERT_FALSE(catalogue.empty());
  ServerHarness h("token");
  h.token_file = h.run_dir() + "/token";
  std::ofstream(h.token_file) << "s3cret-token\n";
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue)));
  ASSERT_TRUE(WaitForServing(h)) << h.server_log();
  v1::StatusResponse s;
  EXPECT_FALSE(h.Status(&s, "wrong-token"));
  auto stub = LearnerStub(h.address());
  {
    grpc::ClientContext ctx;
    v1::JoinRequest req;
    req.set_protocol_version(v1::PROTOCOL_VERSION_1);
    req.set_max_environments(4);
    v1::JoinResponse resp;
    grpc::Status st = stub->Join(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  // A worker with the token trains.
  ASSERT_TRUE(h.StartWorker());
  EXPECT_TRUE(h.WaitForIteration(1, seconds(120))) << h.server_log();
}

TEST(Security, TlsWithGeneratedCertificate) {
  const std::string catalogue = SharedCatalogueDir();
  ASSERT_FALSE(catalogue.empty());
  ServerHarness h("tls");
  const std::string cert = h.run_dir() + "/server.crt", key = h.run_dir() + "/server.key";
  const std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
                          "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " + key +
                          " -out " + cert + " > " + h.run_dir() + "/openssl.log 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadFile(h.run_dir() + "/openssl.log");
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue), {"--tls-cert", cert, "--tls-key", key}));
  ASSERT_TRUE(h.StartWorker({"--tls-ca", cert}));
  auto channel = rpc::MakeChannel(h.address(), {cert, ""});
  ASSERT_TRUE(channel.ok());
  auto admin = v1::Admin::NewStub(*channel);
  ASSERT_TRUE(WaitFor(
      [&] {
        grpc::ClientContext ctx;
        ctx.set_deadline(std::chrono::system_clock::now() + seconds(2));
        v1::StatusResponse s;
        return admin->Status(&ctx, {}, &s).ok() && s.iteration() >= 1;
      },
      seconds(120)))
      << h.server_log();
  // Plain text is refused by a TLS port.
  v1::StatusResponse s;
  EXPECT_FALSE(h.Status(&s));
}

// Joins, waits for an assignment and returns the stream (ready to send reports).
struct RawWorker {
  grpc::ClientContext ctx;
  std::unique_ptr<grpc::ClientReaderWriter<v1::WorkerMessage, v1::ServerMessage>> stream;
  std::string id;
  v1::Assignment assignment;
};

bool JoinRaw(v1::Learner::Stub& stub, RawWorker* w) {
  grpc::ClientContext jctx;
  v1::JoinRequest req;
  req.set_protocol_version(v1::PROTOCOL_VERSION_1);
  req.set_max_environments(2);
  req.set_worker_name("raw");
  v1::JoinResponse resp;
  if (!stub.Join(&jctx, req, &resp).ok()) return false;
  w->id = resp.worker_id();
  w->stream = stub.Rollout(&w->ctx);
  v1::WorkerMessage hello;
  hello.set_worker_id(w->id);
  hello.mutable_step();
  if (!w->stream->Write(hello)) return false;
  v1::ServerMessage in;
  if (!w->stream->Read(&in) || !in.has_assignment()) return false;
  w->assignment = in.assignment();
  return w->assignment.slots_size() > 0;
}

v1::EnvStep GoodFirstReport(int slot) {
  v1::EnvStep e;
  e.set_slot_id(slot);
  auto* o = e.mutable_obs();
  for (int i = 0; i < 43; ++i) o->add_state(0.f);
  for (v1::Pose* p : {o->mutable_object_pose(), o->mutable_part_pose(), o->mutable_hand_pose(),
                      o->mutable_finger1_pose(), o->mutable_finger2_pose()}) {
    p->set_qw(1.f);
  }
  return e;
}

// Sends one WorkerStep built by `mutate` from valid first reports and expects
// the stream to end with `code` and a message containing `field`.
void ExpectRejected(v1::Learner::Stub& stub, const std::function<void(v1::WorkerStep*)>& mutate,
                    grpc::StatusCode code, const std::string& field) {
  RawWorker w;
  ASSERT_TRUE(JoinRaw(stub, &w));
  v1::WorkerMessage msg;
  msg.set_worker_id(w.id);
  v1::WorkerStep* step = msg.mutable_step();
  step->set_assignment_version(w.assignment.assignment_version());
  for (const auto& s : w.assignment.slots()) *step->add_envs() = GoodFirstReport(s.slot_id());
  mutate(step);
  w.stream->Write(msg);
  w.stream->WritesDone();
  v1::ServerMessage in;
  while (w.stream->Read(&in)) {
  }
  grpc::Status st = w.stream->Finish();
  EXPECT_EQ(st.error_code(), code) << st.error_message();
  EXPECT_NE(st.error_message().find(field), std::string::npos) << st.error_message();
}

TEST(BadInput, MalformedWorkerMessagesAreRejectedAndTrainingContinues) {
  const std::string catalogue = SharedCatalogueDir();
  ASSERT_FALSE(catalogue.empty());
  ServerHarness h("bad_input");
  auto cfg = TinyRunConfig(catalogue);
  cfg["replicas"] = 3;  // 6 slots: the raw workers get some, the real one the rest
  ASSERT_TRUE(h.StartServer(cfg));
  ASSERT_TRUE(WaitForServing(h)) << h.server_log();
  auto stub = LearnerStub(h.address());
  // Bad joins.
  {
    grpc::ClientContext ctx;
    v1::JoinRequest req;
    req.set_protocol_version(v1::PROTOCOL_VERSION_1);
    req.set_max_environments(0);
    v1::JoinResponse resp;
    grpc::Status st = stub->Join(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("max_environments"), std::string::npos);
  }
  {
    grpc::ClientContext ctx;
    v1::JoinRequest req;
    req.set_max_environments(1);
    v1::JoinResponse resp;
    EXPECT_EQ(stub->Join(&ctx, req, &resp).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    grpc::ClientContext ctx;
    v1::FetchAssetRequest req;
    req.set_asset_hash("no-such-hash");
    auto reader = stub->FetchAsset(&ctx, req);
    v1::AssetChunk c;
    while (reader->Read(&c)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }
  // Bad rollout messages, one stream each.
  ExpectRejected(*stub, [](v1::WorkerStep* s) { s->mutable_envs(0)->mutable_obs()->set_state(17, NAN); },
                 grpc::StatusCode::INVALID_ARGUMENT, "obs.state[17]");
  ExpectRejected(*stub, [](v1::WorkerStep* s) { s->mutable_envs(0)->mutable_obs()->add_state(1.f); },
                 grpc::StatusCode::INVALID_ARGUMENT, "obs.state has 44 values");
  ExpectRejected(*stub, [](v1::WorkerStep* s) { s->mutable_envs(0)->set_slot_id(9999); },
                 grpc::StatusCode::INVALID_ARGUMENT, "slot_id 9999");
  ExpectRejected(*stub,
                 [](v1::WorkerStep* s) { s->mutable_envs(0)->mutable_obs()->mutable_part_pose()->set_qw(2.f); },
                 grpc::StatusCode::INVALID_ARGUMENT, "part_pose quaternion");
  ExpectRejected(*stub, [](v1::WorkerStep* s) { s->set_assignment_version(12345); },
                 grpc::StatusCode::FAILED_PRECONDITION, "assignment_version");
  ExpectRejected(*stub,
                 [](v1::WorkerStep* s) {
                   auto* e = s->mutable_envs(0);
                   e->set_has_outcome(true);
                   e->set_reward(1.f);
                 },
                 grpc::StatusCode::INVALID_ARGUMENT, "first report");
  // A real worker still trains on the same server.
  ASSERT_TRUE(h.server().Running());
  ASSERT_TRUE(h.StartWorker());
  EXPECT_TRUE(h.WaitForIteration(2, seconds(120))) << h.server_log();
}

// Found by the TSan run on a starved machine: a worker whose Join reply
// came after its own deadline joined again, and every such attempt stayed in
// Status as a worker with no stream, for good. A Join without its stream is
// forgotten after worker_timeout; a stream that comes later for it is told to
// join again; training then starts with a real worker.
TEST(BadInput, JoinsWithoutAStreamAreForgotten) {
  const std::string catalogue = SharedCatalogueDir();
  ASSERT_FALSE(catalogue.empty());
  ServerHarness h("unopened_joins");
  ASSERT_TRUE(h.StartServer(TinyRunConfig(catalogue)));
  ASSERT_TRUE(WaitForServing(h)) << h.server_log();
  auto stub = LearnerStub(h.address());
  std::string first_id;
  for (int i = 0; i < 3; ++i) {
    grpc::ClientContext ctx;
    v1::JoinRequest req;
    req.set_protocol_version(v1::PROTOCOL_VERSION_1);
    req.set_max_environments(2);
    req.set_worker_name("joins-and-leaves");
    v1::JoinResponse resp;
    ASSERT_TRUE(stub->Join(&ctx, req, &resp).ok());
    if (i == 0) first_id = resp.worker_id();
  }
  v1::StatusResponse s;
  ASSERT_TRUE(h.Status(&s));
  EXPECT_EQ(s.workers_size(), 3);
  // worker_timeout_s is 5 s (scaled) in the tiny run.
  EXPECT_TRUE(WaitFor([&] { return h.Status(&s) && s.workers_size() == 0; }, seconds(30)))
      << s.workers_size() << " workers listed\n" << h.server_log();
  EXPECT_NE(h.server_log().find("opened no stream"), std::string::npos);
  {
    grpc::ClientContext ctx;
    auto stream = stub->Rollout(&ctx);
    v1::WorkerMessage hello;
    hello.set_worker_id(first_id);
    hello.mutable_step();
    stream->Write(hello);
    stream->WritesDone();
    v1::ServerMessage in;
    while (stream->Read(&in)) {
    }
    grpc::Status st = stream->Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message();
    EXPECT_NE(st.error_message().find("call Join"), std::string::npos) << st.error_message();
  }
  ASSERT_TRUE(h.StartWorker());
  EXPECT_TRUE(h.WaitForIteration(2, seconds(120))) << h.server_log();
}

}  // namespace
}  // namespace e2eaff::testing
