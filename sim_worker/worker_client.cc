#include "sim_worker/worker_client.h"

#include <time.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <map>
#include <thread>

#include "absl/strings/str_cat.h"

namespace e2eaff::sim {
namespace {

// CPU time of the whole worker (physics threads included): what the
// server's core-seconds split charges to physics.
double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

WorkerClient::WorkerClient(WorkerOptions options, EnvRunner* runner)
    : options_(std::move(options)), runner_(runner), cache_(options_.cache_dir) {}

void WorkerClient::Shutdown() {
  shutdown_ = true;
  std::lock_guard<std::mutex> lock(ctx_mu_);
  if (live_ctx_ != nullptr) live_ctx_->TryCancel();
}

absl::Status WorkerClient::Run() {
  auto backoff = options_.initial_backoff;
  int sessions = 0;
  while (!shutdown_) {
    auto channel = rpc::MakeChannel(options_.server_address, options_.tls);
    if (!channel.ok()) return channel.status();
    auto stub = v1::Learner::NewStub(*channel);
    const auto started = std::chrono::steady_clock::now();
    absl::Status st = Session(*stub);
    if (shutdown_) break;
    if (st.code() == absl::StatusCode::kUnauthenticated ||
        st.code() == absl::StatusCode::kPermissionDenied) {
      return st;  // retrying cannot help
    }
    if (std::chrono::steady_clock::now() - started > std::chrono::seconds(10)) {
      backoff = options_.initial_backoff;  // a long session: start the backoff over
    }
    std::cerr << "[" << options_.name << "] session ended: " << st << "; re-joining in "
              << backoff.count() << " ms\n";
    if (options_.max_sessions > 0 && ++sessions >= options_.max_sessions) return st;
    auto until = std::chrono::steady_clock::now() + backoff;
    while (!shutdown_ && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    backoff = std::min(backoff * 2, options_.max_backoff);
  }
  return absl::OkStatus();
}

absl::Status WorkerClient::Session(v1::Learner::Stub& stub) {
  v1::JoinRequest join;
  join.set_protocol_version(v1::PROTOCOL_VERSION_1);
  join.set_worker_name(options_.name);
  char host[256] = {0};
  gethostname(host, sizeof(host) - 1);
  join.set_hostname(host);
  join.set_pid(getpid());
  join.set_max_environments(options_.max_envs);
  join.set_threads(options_.threads);
  v1::JoinResponse joined;
  {
    grpc::ClientContext ctx;
    rpc::AttachToken(ctx, options_.token);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    grpc::Status st = stub.Join(&ctx, join, &joined);
    if (!st.ok()) return absl::Status(static_cast<absl::StatusCode>(st.error_code()),
                                      absl::StrCat("Join: ", st.error_message()));
  }
  sessions_.fetch_add(1);
  std::cerr << "[" << options_.name << "] joined as " << joined.worker_id() << "\n";

  grpc::ClientContext ctx;
  rpc::AttachToken(ctx, options_.token);
  {
    std::lock_guard<std::mutex> lock(ctx_mu_);
    if (shutdown_) return absl::CancelledError("shutting down");
    live_ctx_ = &ctx;
  }
  struct Clear {
    WorkerClient* self;
    ~Clear() {
      std::lock_guard<std::mutex> lock(self->ctx_mu_);
      self->live_ctx_ = nullptr;
    }
  } clear{this};
  auto stream = stub.Rollout(&ctx);
  v1::WorkerMessage out;
  out.set_worker_id(joined.worker_id());
  out.mutable_step();  // hello: no environments yet
  if (!stream->Write(out)) {
    return absl::UnavailableError(absl::StrCat("Rollout: ", stream->Finish().error_message()));
  }
  int64_t assignment_version = 0;
  v1::ServerMessage in;
  std::vector<v1::EnvStep> reports;
  while (stream->Read(&in)) {
    out.Clear();
    out.set_worker_id(joined.worker_id());
    v1::WorkerStep* step = out.mutable_step();
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = ProcessCpuSeconds();
    reports.clear();
    if (in.has_stop()) {
      stream->WritesDone();
      stream->Finish();
      return absl::CancelledError(absl::StrCat("server sent stop: ", in.stop().reason()));
    } else if (in.has_assignment()) {
      const v1::Assignment& a = in.assignment();
      std::map<std::string, std::string> dirs;
      for (const auto& slot : a.slots()) {
        if (dirs.count(slot.asset_hash())) continue;
        auto dir = cache_.Get(stub, options_.token, joined.worker_id(), slot.asset_hash());
        if (!dir.ok()) return dir.status();
        dirs[slot.asset_hash()] = *dir;
      }
      if (auto st = runner_->Configure(a, dirs); !st.ok()) return st;
      if (auto st = runner_->ResetAll(&reports); !st.ok()) return st;
      assignment_version = a.assignment_version();
      std::cerr << "[" << options_.name << "] assignment " << assignment_version << ": "
                << a.slots_size() << " environments\n";
    } else if (in.has_actions()) {
      const v1::Actions& act = in.actions();
      const int n = act.slot_ids_size();
      const int dim = runner_->action_dim();
      if (act.actions().values_size() != n * dim) {
        return absl::InvalidArgumentError(absl::StrCat("server sent ", act.actions().values_size(),
                                                       " action values for ", n, " slots x ", dim));
      }
      std::vector<int> ids(act.slot_ids().begin(), act.slot_ids().end());
      std::vector<float> values(act.actions().values().begin(), act.actions().values().end());
      std::vector<int> resets(act.reset_slot_ids().begin(), act.reset_slot_ids().end());
      if (auto st = runner_->Step(ids, values, resets, {act.scripted(), act.script_applied_share()}, &reports); !st.ok()) return st;
      step->set_policy_version(act.policy_version());
    } else {
      return absl::InvalidArgumentError("server message without content");
    }
    step->set_assignment_version(assignment_version);
    for (auto& r : reports) *step->add_envs() = std::move(r);
    step->set_physics_seconds(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    step->set_cpu_seconds(ProcessCpuSeconds() - cpu0);
    if (!stream->Write(out)) break;
    steps_sent_.fetch_add(1);
  }
  grpc::Status st = stream->Finish();
  return absl::Status(static_cast<absl::StatusCode>(st.error_code()),
                      absl::StrCat("Rollout: ", st.error_message()));
}

}  // namespace e2eaff::sim
