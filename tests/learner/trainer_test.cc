// Config parsing, observation assembly, contact buffers / GT, the Trainer
// protocol (waiting, joining, dropping slots), variants, checkpoints (round
// trip, exact resume, corruption). Torch-free: uses only the facade.
#include <limits>
#include <atomic>
#include <thread>

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>

#include "learner/checkpoint_file.h"
#include "learner/config.h"
#include "learner/contact_buffer.h"
#include "learner/demo_replay.h"
#include "learner/observation.h"
#include "learner/policy_export.h"
#include "learner/trainer.h"
#include "tests/learner/toy_env.h"

namespace e2eaff::learner {
namespace {

using testing::ToyEnv;

std::string Tmp(const std::string& name) {
  std::string d = ::testing::TempDir() + "/learner_" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

TEST(Config, RejectsUnknownKeysAndBadValuesNamingTheField) {
  auto r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"ppo": {"horizonn": 3}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("ppo.horizonn"), std::string::npos) << r.status();
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"ppo": {"clip": 2}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("ppo.clip"), std::string::npos) << r.status();
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"contact_predictor": {"sa": [{"npoint": 4, "mlp": [0]}]}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("contact_predictor.sa[0].mlp[0]"), std::string::npos) << r.status();
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"task": "fly"})"));
  EXPECT_FALSE(r.ok());
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"cp_training": {"success_signal": "sometimes"}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("cp_training.success_signal"), std::string::npos) << r.status();
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"cp_training": {"moved_threshold": 0}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("cp_training.moved_threshold"), std::string::npos) << r.status();
  r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"actor_critic": {"value_norm_decay": 1}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("actor_critic.value_norm_decay"), std::string::npos) << r.status();
}

TEST(Config, TaskDefaultsAndRoundTrip) {
  auto r = LearnerConfig::FromJson(nlohmann::json::parse(R"({"task": "pull_drawer", "cp_training": {"lr": 0.002}})"));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->cp_training.epochs, 2);
  EXPECT_FLOAT_EQ(r->cp_training.loss_weight, 100.f);
  EXPECT_DOUBLE_EQ(r->cp_training.lr, 0.002);
  EXPECT_FLOAT_EQ(r->reward.mpr_coef, 0.01f);
  auto back = LearnerConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->ToJson(), r->ToJson());
  EXPECT_FALSE(r->ToJson()["cp_training"].contains("success_signal")) << "the method's value is left out";
  r->cp_training.success_signal = "any_step";
  back = LearnerConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->cp_training.success_signal, "any_step");
  r->cp_training.success_signal = "moved";
  r->cp_training.moved_threshold = 0.03f;
  back = LearnerConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->cp_training.success_signal, "moved");
  EXPECT_FLOAT_EQ(back->cp_training.moved_threshold, 0.03f);
  EXPECT_FALSE(r->ToJson()["actor_critic"].contains("value_norm")) << "the method's value is left out";
  r->actor_critic.value_norm = true;
  r->actor_critic.value_norm_decay = 0.9f;
  back = LearnerConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(back->actor_critic.value_norm);
  EXPECT_FLOAT_EQ(back->actor_critic.value_norm_decay, 0.9f);
  LearnerConfig d;  // method defaults
  EXPECT_EQ(d.ppo.horizon, 16);
  EXPECT_EQ(d.contact_predictor.sa[0].npoint, 1024);
  EXPECT_FLOAT_EQ(d.cp_training.success_gate, 0.1f);
}

TEST(Config, PresetFilesParse) {
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  const std::string dir = std::string(src ? src : ".") + "/configs";
  int n = 0;
  for (const char* f : {"learner_method.json", "learner_small.json"}) {
    std::ifstream in(dir + "/" + f);
    ASSERT_TRUE(in) << dir << "/" << f;
    auto r = LearnerConfig::FromJson(nlohmann::json::parse(in));
    ASSERT_TRUE(r.ok()) << f << ": " << r.status();
    ++n;
    if (std::string(f) == "learner_method.json") {
      EXPECT_EQ(r->observation.object_points, 2048);
      EXPECT_EQ(r->actor_critic.point_mlp.back(), 256);
      EXPECT_EQ(r->ppo.num_envs, 352);
      EXPECT_EQ(r->ppo.minibatches, 8);
    }
  }
  EXPECT_EQ(n, 2);
}

// Observation on constructed poses against hand-computed points and MP.
TEST(Observation, MatchesHandComputation) {
  ObservationConfig oc;
  oc.object_points = 4;
  oc.finger_points = 1;
  PreparedObject po;
  po.points = {{1, 0, 0}, {0, 20, 0}, {0, 0, 1}, {0, 1, 0}};
  po.on_target = {0, 0, 1, 1};
  po.mask_f = {0, 0, 1, 1};
  po.closed_in_object = po.points;
  std::vector<float> map = {0.95f, 0.5f, 0.9f, 0.85f};
  EnvState env;
  env.object.position = {1, 0, 0};
  env.object.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(M_PI / 2, Eigen::Vector3f::UnitZ()));
  env.part.position = {0, 1, 0};
  env.part.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(M_PI / 2, Eigen::Vector3f::UnitX()));
  env.finger1.position = {1, 1, 1};
  env.finger2.position = {0, 0, 0};
  env.root_position = {0.5f, 0, 0};
  env.hand_tip = {0.2f, 0.5f, 0.5f};
  for (int d = 0; d < 43; ++d) env.state[d] = 0.1f * d;
  geometry::Points f1 = {{0, 0, 0.1f}}, f2 = {{0, 0, 0}};
  ObservationSwitches sw;
  sw.task_index = 2;
  sw.num_tasks = 4;
  std::vector<float> cloud(6 * 6), state(53);
  Eigen::Vector3f mp = AssembleObservation(oc, po, map, f1, f2, env, sw, cloud.data(), state.data());
  const float expect[6][6] = {{0.5f, 1, 0, 0, 0, 0},    {-5, 0, 0, 0, 0, 0},  // clipped x
                              {-0.5f, 0, 0, 1, 0.9f, 0}, {-0.5f, 1, 1, 1, 0.85f, 0},
                              {0.5f, 1, 1.1f, 0, 0, 1},  {-0.5f, 0, 0, 0, 0, 1}};
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(cloud[i * 6 + k], expect[i][k], 1e-5) << "point " << i << " ch " << k;
  EXPECT_NEAR(mp.x(), 0.f, 1e-6);
  EXPECT_NEAR(mp.y(), 0.5f, 1e-6);
  EXPECT_NEAR(mp.z(), 0.5f, 1e-6);
  for (int d = 0; d < 43; ++d) EXPECT_NEAR(state[d], std::min(5.f, 0.1f * d), 1e-6);
  const float mpo[6] = {0.5f, -0.5f, -0.5f, -0.2f, 0, 0};
  for (int d = 0; d < 6; ++d) EXPECT_NEAR(state[43 + d], mpo[d], 1e-6) << d;
  for (int t = 0; t < 4; ++t) EXPECT_EQ(state[49 + t], t == 2 ? 1.f : 0.f);
  RewardConfig rc;
  EXPECT_NEAR(MaxPointReward(rc, env.hand_tip, mp), 0.1f / (1.04f * 1.04f), 1e-6);
  EXPECT_NEAR(MaxPointReward(rc, mp + Eigen::Vector3f(0.05f, 0, 0), mp), 0.1f * 2 / (1.0025f * 1.0025f), 1e-6);
  // Switches off: no affordance channel, zero MPO.
  sw.affordance_channel = false;
  sw.mpo = false;
  AssembleObservation(oc, po, map, f1, f2, env, sw, cloud.data(), state.data());
  EXPECT_EQ(cloud[2 * 6 + 4], 0.f);
  for (int d = 43; d < 49; ++d) EXPECT_EQ(state[d], 0.f);
  // previous_actions off: dims 33..41 zeroed, the others as before.
  oc.previous_actions = false;
  AssembleObservation(oc, po, map, f1, f2, env, sw, cloud.data(), state.data());
  for (int d = 0; d < 43; ++d)
    EXPECT_NEAR(state[d], d >= 33 && d <= 41 ? 0.f : std::min(5.f, 0.1f * d), 1e-6) << d;
  auto parsed = LearnerConfig::FromJson(nlohmann::json::parse(R"({"observation": {"previous_actions": false}})"));
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_FALSE(parsed->observation.previous_actions);
  EXPECT_EQ(parsed->ToJson()["observation"]["previous_actions"], false);
  EXPECT_FALSE(LearnerConfig().ToJson()["observation"].contains("previous_actions"));
}

// episode_progress_steps: one dim after the one-hot, the step counter over
// the episode's length, clipped to [0, 1]; absent (and the state 49 wide
// plus the one-hot) when off.
TEST(Observation, EpisodeProgressDimFollowsTheOneHot) {
  LearnerConfig c;
  c.variant.multi_task = true;
  c.variant.num_tasks = 4;
  EXPECT_EQ(c.PolicyStateDim(), 53);
  c.observation.episode_progress_steps = 192;
  EXPECT_EQ(c.PolicyStateDim(), 54);
  EXPECT_EQ(c.ProgressDim(), 53);
  PreparedObject po;
  po.points = {{0, 0, 0}};
  po.on_target = {1};
  po.mask_f = {1};
  po.closed_in_object = po.points;
  EnvState env;
  ObservationSwitches sw;
  sw.task_index = 1;
  sw.num_tasks = 4;
  sw.progress_dim = c.ProgressDim();
  std::vector<float> cloud(6), state(54, -7.f);
  const std::pair<int, float> cases[] = {{0, 0.f}, {48, 0.25f}, {192, 1.f}, {std::numeric_limits<int>::max(), 1.f}};
  for (const auto& [step, expect] : cases) {
    env.episode_step = step;
    AssembleObservation(c.observation, po, {0.5f}, {}, {}, env, sw, cloud.data(), state.data());
    EXPECT_FLOAT_EQ(state[53], expect) << "step " << step;
    for (int t = 0; t < 4; ++t) EXPECT_EQ(state[49 + t], t == 1 ? 1.f : 0.f);
  }
  auto parsed = LearnerConfig::FromJson(nlohmann::json::parse(R"({"observation": {"episode_progress_steps": 192}})"));
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->observation.episode_progress_steps, 192);
  EXPECT_EQ(parsed->ToJson()["observation"]["episode_progress_steps"], 192);
  EXPECT_FALSE(LearnerConfig().ToJson()["observation"].contains("episode_progress_steps"));
  auto bad = LearnerConfig::FromJson(nlohmann::json::parse(R"({"observation": {"episode_progress_steps": -1}})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(std::string(bad.status().message()).find("episode_progress_steps"), std::string::npos) << bad.status();
}

// DemoReplay: only the rows marked kept are offered; beyond the capacity a
// uniform sample stays; Save/Load round-trips; a file of other shapes is
// refused and leaves the replay as it was.
TEST(DemoReplay, KeepsAUniformSampleOfTheOfferedRows) {
  const int64_t P = 3, S = 2, A = 1, cap = 40;
  DemoReplay r(cap, P, S, A);
  std::mt19937_64 rng(5);
  for (int batch = 0; batch < 50; ++batch) {
    const int64_t M = 20;
    torch::Tensor id = torch::arange(batch * M, (batch + 1) * M, torch::kFloat);
    torch::Tensor keep = (torch::arange(M) % 2 == 0).to(torch::kFloat);  // even rows only
    r.Add(id.view({M, 1, 1}).expand({M, P, 6}), id.view({M, 1}).expand({M, S}), id.view({M, 1}), keep, rng);
  }
  EXPECT_EQ(r.offered(), 500);
  EXPECT_EQ(r.size(), cap);
  torch::Tensor c, st, l;
  r.Sample(400, rng, &c, &st, &l);
  EXPECT_TRUE(torch::equal(l.squeeze(1).fmod(2), torch::zeros({400})));  // never an odd (unkept) row
  EXPECT_TRUE(torch::equal(c.select(2, 4).select(1, 2), l.squeeze(1)));  // rows stay whole
  // Uniform over the offers: the kept ones are not just the first 40.
  EXPECT_GT(l.max().item<float>(), 500.f);
  EXPECT_LT(l.min().item<float>(), 500.f);
  torch::serialize::OutputArchive out;
  r.Save(&out);
  std::ostringstream os;
  out.save_to(os);
  const std::string bytes = os.str();
  DemoReplay back(cap, P, S, A);
  torch::serialize::InputArchive in;
  in.load_from(bytes.data(), bytes.size());
  ASSERT_TRUE(back.Load(&in).ok());
  EXPECT_EQ(back.size(), cap);
  EXPECT_EQ(back.offered(), 500);
  std::mt19937_64 a(9), b(9);
  torch::Tensor c1, s1, l1, c2, s2, l2;
  r.Sample(10, a, &c1, &s1, &l1);
  back.Sample(10, b, &c2, &s2, &l2);
  EXPECT_TRUE(torch::equal(c1, c2) && torch::equal(l1, l2));
  DemoReplay other(cap, P + 1, S, A);
  torch::serialize::InputArchive in2;
  in2.load_from(bytes.data(), bytes.size());
  absl::Status st2 = other.Load(&in2);
  EXPECT_EQ(st2.code(), absl::StatusCode::kDataLoss) << st2;
  EXPECT_EQ(other.size(), 0);
}

TEST(ContactBuffer, EvictionRules) {
  std::mt19937_64 rng(1);
  ContactBuffer b(4);
  for (int i = 0; i < 10; ++i) b.Add({Eigen::Vector3f(i, 0, 0), static_cast<float>(i)}, "random", rng);
  EXPECT_EQ(b.size(), 4u);
  ContactBuffer low(3);
  for (float r : {5.f, 1.f, 3.f, 4.f}) low.Add({Eigen::Vector3f::Zero(), r}, "lowest_reward", rng);
  std::vector<float> rs;
  for (const auto& x : low.records()) rs.push_back(x.reward);
  std::sort(rs.begin(), rs.end());
  EXPECT_EQ(rs, (std::vector<float>{3.f, 4.f, 5.f}));
}

TEST(DynamicGroundTruth, EqualsBruteForceEq1) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(0.f, 0.5f);
  std::vector<PreparedObject> objs(2);
  std::vector<ContactBuffer> bufs(2, ContactBuffer(512));
  for (int o = 0; o < 2; ++o) {
    for (int i = 0; i < 300; ++i) {
      objs[o].points.emplace_back(u(rng), u(rng), u(rng));
      objs[o].on_target.push_back(i % 3 != 0);
      objs[o].mask_f.push_back(i % 3 != 0 ? 1.f : 0.f);
    }
    for (int c = 0; c < (o == 0 ? 40 : 5); ++c) bufs[o].Add({Eigen::Vector3f(u(rng), u(rng), u(rng)), 0.f}, "random", rng);
  }
  for (const char* norm : {"per_object", "global"}) {
    ContactBufferConfig cc;
    cc.gt_normalization = norm;
    auto gt = DynamicGroundTruth(cc, objs, bufs);
    std::vector<std::vector<double>> cnt(2);
    double gmax = 0;
    for (int o = 0; o < 2; ++o)
      for (int i = 0; i < 300; ++i) {
        double c = 0;
        for (const auto& q : bufs[o].records()) c += (objs[o].points[i] - q.position_in_part).squaredNorm() <= 0.1f * 0.1f ? 1 : 0;
        cnt[o].push_back(objs[o].on_target[i] ? c : 0);
        gmax = std::max(gmax, cnt[o].back());
      }
    for (int o = 0; o < 2; ++o) {
      const double mx = std::string(norm) == "global" ? gmax : *std::max_element(cnt[o].begin(), cnt[o].end());
      ASSERT_GT(mx, 0);
      for (int i = 0; i < 300; ++i) EXPECT_NEAR(gt[o][i], cnt[o][i] / (mx + 1e-6) * objs[o].mask_f[i], 1e-5);
    }
  }
}

// Drives a Trainer with ToyEnvs keyed by slot ids; logs every action and
// update statistic so that two runs can be compared bit for bit.
struct Driver {
  std::map<int32_t, ToyEnv> envs;
  std::map<int32_t, EnvStep> msg;
  std::map<int32_t, bool> waiting;
  std::vector<float> log;
  std::vector<UpdateStats> updates;
  // Set: while the trainer asks for scripted actions, the "worker" reports
  // this one and, when the trainer's applied share is above one half,
  // applies it instead of the trainer's (the warm start; labels only after it).
  std::optional<std::array<float, 11>> script;
  bool scripted_now = false, apply_script = false;
  // Set: every step reports this task reward instead of the toy's.
  std::optional<float> constant_reward;

  void AddEnv(int32_t slot, int object) {
    ToyEnv e;
    e.object = object;
    envs[slot] = e;
    EnvStep s;
    s.slot = slot;
    s.object = object;
    s.now = e.State();
    msg[slot] = s;
    waiting[slot] = false;
  }
  void Apply(int32_t slot, const std::array<float, 11>& given) {
    for (float x : given) log.push_back(x);
    EnvStep& s = msg[slot];
    const bool applied = scripted_now && apply_script;
    const std::array<float, 11>& a = applied ? *script : given;
    envs[slot].Step(a, &s);
    if (constant_reward) s.task_reward = *constant_reward;
    s.has_scripted_action = scripted_now;
    s.scripted_action = scripted_now ? *script : a;
    s.script_applied = applied;
  }
  // One tick: all non-waiting envs act; runs Update when ready.
  absl::Status Tick(Trainer& tr) {
    StepBatch b;
    for (auto& [slot, s] : msg)
      if (!waiting[slot]) b.envs.push_back(s);
    auto r = tr.Act(b);
    if (!r.ok()) return r.status();
    scripted_now = script.has_value() && tr.ScriptedActing();
    apply_script = tr.ScriptAppliedShare() > 0.5f;
    for (size_t i = 0; i < r->slot.size(); ++i) {
      log.push_back(r->total_reward[i]);
      if (r->acted[i]) Apply(r->slot[i], r->actions[i]);
      else waiting[r->slot[i]] = true;
    }
    if (overlapped) return OverlappedSchedule(tr);
    if (tr.ReadyForUpdate()) {
      auto u = tr.Update();
      if (!u.ok()) return u.status();
      Record(u->stats);
      Release(u->released, tr);
    }
    return absl::OkStatus();
  }
  // The overlapped schedule with a fixed timing (so that a run is
  // reproducible): an update started at one tick is finished `finish_after`
  // ticks later; meanwhile the envs act with the previous policy.
  bool overlapped = false;
  int finish_after = 2;
  int ticks_in_flight = 0;
  absl::Status OverlappedSchedule(Trainer& tr) {
    if (tr.UpdateInFlight()) {
      if (++ticks_in_flight < finish_after) return absl::OkStatus();
      auto u = tr.FinishUpdate();
      if (!u.ok()) return u.status();
      Record(u->stats);
      ticks_in_flight = 0;
    } else if (tr.ReadyForUpdate()) {
      auto r = tr.StartUpdate();
      if (!r.ok()) return r.status();
      Release(*r, tr);
    }
    return absl::OkStatus();
  }
  void Record(const UpdateStats& st) {
    updates.push_back(st);
    for (double v : {st.policy_loss, st.value_loss, st.kl, st.lr, st.cp_loss, st.mean_success})
      log.push_back(static_cast<float>(v));
  }
  void Release(const ActResult& r, const Trainer& tr) {
    scripted_now = script.has_value() && tr.ScriptedActing();
    apply_script = tr.ScriptAppliedShare() > 0.5f;
    for (size_t i = 0; i < r.slot.size(); ++i) {
      waiting[r.slot[i]] = false;
      Apply(r.slot[i], r.actions[i]);
    }
  }
  absl::Status RunIterations(Trainer& tr, int n) {
    const int64_t target = tr.iteration() + n;
    for (int guard = 0; tr.iteration() < target && guard < 10000; ++guard) {
      absl::Status st = Tick(tr);
      if (!st.ok()) return st;
    }
    return absl::OkStatus();
  }
};

std::unique_ptr<Trainer> MakeTrainer(const LearnerConfig& c, int objects = 2) {
  auto t = Trainer::Create(c, testing::ToyObjects(objects, 300), testing::ToyFingers(c.observation.finger_points),
                           {"hash_a", "hash_b"});
  EXPECT_TRUE(t.ok()) << t.status();
  return t.ok() ? std::move(*t) : nullptr;
}

// A resumed run continues the uninterrupted one bit for bit: `at_save` is
// the driver as it was when the checkpoint was written (copied then),
// `uninterrupted` that driver after `iterations` more on the original
// trainer, `loaded` a trainer that loaded the checkpoint.
void ExpectContinuationMatches(const Driver& uninterrupted, Driver at_save, Trainer& loaded, int iterations) {
  const size_t prefix = at_save.log.size();
  at_save.log.clear();
  ASSERT_TRUE(at_save.RunIterations(loaded, iterations).ok());
  ASSERT_EQ(uninterrupted.log.size(), prefix + at_save.log.size());
  EXPECT_EQ(0, std::memcmp(uninterrupted.log.data() + prefix, at_save.log.data(), at_save.log.size() * sizeof(float)));
}

// The workers' scripted action in the warm-start tests.
constexpr std::array<float, 11> kScriptAction{0.5f, -0.5f, 0.25f, 0.f, 0.75f, -0.25f, 0.5f, 0.f, -0.75f, 0.5f, 0.5f};

// A driver whose "workers" report kScriptAction (and apply it in a warm
// start), with slot i on objects[i].
Driver ScriptedDriver(std::initializer_list<int> objects) {
  Driver d;
  d.script = kScriptAction;
  int32_t slot = 0;
  for (int o : objects) d.AddEnv(slot++, o);
  return d;
}

// Mean over the driver's environments of |deterministic action - target|^2.
double MeanErrorTo(Trainer& t, const Driver& d, const std::array<float, 11>& target) {
  StepBatch b;
  for (const auto& [slot, s] : d.msg) b.envs.push_back(s);
  auto r = t.Act(b, ActMode::kEvaluate);  // deterministic: the clipped mean
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok() || r->actions.empty()) return 0;
  double err = 0;
  for (const auto& a : r->actions)
    for (int k = 0; k < 11; ++k) err += std::pow(a[k] - target[k], 2);
  return err / r->actions.size();
}

TEST(Trainer, ProtocolWaitingJoiningDropping) {
  LearnerConfig c = testing::TinyConfig();
  auto tr = MakeTrainer(c);
  ASSERT_TRUE(tr);
  Driver d;
  d.AddEnv(10, 0);
  d.AddEnv(11, 1);
  d.AddEnv(12, 0);
  const int H = c.ppo.horizon;
  for (int k = 0; k < H; ++k) {
    ASSERT_TRUE(d.Tick(*tr).ok());
    EXPECT_FALSE(tr->ReadyForUpdate());
  }
  // A step for slot 12 only would be fine; a waiting slot's step is not.
  ASSERT_TRUE(d.Tick(*tr).ok());  // step H+1: all three wait, update runs
  ASSERT_EQ(d.updates.size(), 1u);
  EXPECT_EQ(d.updates[0].samples, 3 * H);
  EXPECT_EQ(tr->iteration(), 1);
  // A slot joins mid-iteration: acted for, recorded from the next iteration.
  ASSERT_TRUE(d.Tick(*tr).ok());
  d.AddEnv(99, 1);
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  EXPECT_EQ(d.updates.back().samples, 3 * H);
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  EXPECT_EQ(d.updates.back().samples, 4 * H);
  // A worker dies mid-iteration: its slots' partial segments are dropped.
  ASSERT_TRUE(d.Tick(*tr).ok());
  tr->DropSlots({11});
  d.envs.erase(11); d.msg.erase(11); d.waiting.erase(11);
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  EXPECT_EQ(d.updates.back().samples, 3 * H);
  // Stepping a waiting slot is an error and changes nothing.
  for (int k = 0; k < 200 && !d.waiting[10]; ++k) {
    StepBatch b;
    b.envs.push_back(d.msg[10]);
    auto r = tr->Act(b);
    ASSERT_TRUE(r.ok());
    if (r->acted[0]) d.Apply(10, r->actions[0]); else d.waiting[10] = true;
  }
  ASSERT_TRUE(d.waiting[10]);
  StepBatch again;
  again.envs.push_back(d.msg[10]);
  EXPECT_EQ(tr->Act(again).status().code(), absl::StatusCode::kFailedPrecondition);
  // Bad input is rejected with the field named.
  StepBatch bad;
  bad.envs.push_back(d.msg[12]);
  bad.envs[0].object = 7;
  auto r = tr->Act(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("envs[0].object"), std::string::npos);
  bad.envs[0].object = 0;
  bad.envs[0].now.part.position.x() = NAN;
  r = tr->Act(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("envs[0].now.part"), std::string::npos);
  // Evaluation is deterministic and stateless.
  StepBatch ev;
  EnvStep es = d.msg[12];
  es.slot = 500;
  ev.envs.push_back(es);
  auto e1 = tr->Act(ev, ActMode::kEvaluate), e2 = tr->Act(ev, ActMode::kEvaluate);
  ASSERT_TRUE(e1.ok() && e2.ok());
  EXPECT_EQ(e1->actions[0], e2->actions[0]);
  // Maps and queries.
  auto m = tr->ObjectMap(0);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(static_cast<int>(m->size()), c.observation.object_points);
  auto pts = tr->ObjectPoints(0);
  for (size_t i = 0; i < m->size(); ++i) {
    EXPECT_GE((*m)[i], 0.f);
    EXPECT_LE((*m)[i], 1.f);
    if (!pts->on_target[i]) { EXPECT_EQ((*m)[i], 0.f); }
  }
  for (int n : {50, 400}) {
    geometry::LabeledCloud q = testing::ToyCloud(n, 0.3f);
    auto s = tr->QueryMap(q.points, q.on_target);
    ASSERT_TRUE(s.ok()) << s.status();
    ASSERT_EQ(static_cast<int>(s->size()), n);
    for (int i = 0; i < n; ++i)
      if (!q.on_target[i]) { EXPECT_EQ((*s)[i], 0.f); }
  }
  EXPECT_FALSE(tr->QueryMap({}, {}).ok());
  // Batched: each result equals the query alone; a bad query fails alone.
  geometry::LabeledCloud a = testing::ToyCloud(50, 0.3f), b = testing::ToyCloud(400, 0.5f);
  const std::vector<uint8_t> no_mask;
  geometry::Points bad_pts = a.points;
  bad_pts[3].x() = std::numeric_limits<float>::quiet_NaN();
  std::vector<MapQuery> qs(3);
  qs[0].points = &a.points;
  qs[0].mask = &a.on_target;
  qs[1].points = &bad_pts;
  qs[2].points = &b.points;
  qs[2].mask = &no_mask;
  auto batched = tr->QueryMaps(qs);
  ASSERT_EQ(batched.size(), 3u);
  EXPECT_FALSE(batched[1].ok());
  auto alone_a = tr->QueryMap(a.points, a.on_target);
  auto alone_b = tr->QueryMap(b.points, {});
  ASSERT_TRUE(batched[0].ok() && batched[2].ok() && alone_a.ok() && alone_b.ok());
  ASSERT_EQ(batched[0]->size(), 50u);
  ASSERT_EQ(batched[2]->size(), 400u);
  for (int i = 0; i < 50; ++i) EXPECT_NEAR((*batched[0])[i], (*alone_a)[i], 1e-5);
  for (int i = 0; i < 400; ++i) EXPECT_NEAR((*batched[2])[i], (*alone_b)[i], 1e-5);
  // Buffer fill per object.
  const auto fill = tr->ObjectBufferFill();
  ASSERT_EQ(static_cast<int>(fill.size()), tr->num_objects());
  EXPECT_GT(fill[0].capacity, 0);
  EXPECT_GE(fill[0].records, 0);
}

class TrainerSchedules : public ::testing::TestWithParam<bool> {};

// The variants under both schedules (parameter: overlapped): under the
// overlapped one the two-stage switch and the CP rounds happen on the update
// thread and take effect at the commit.
TEST_P(TrainerSchedules, VariantsNoCpAndTwoStage) {
  const bool overlapped = GetParam();
  LearnerConfig c = testing::TinyConfig();
  c.variant.mode = "no_cp";
  auto tr = MakeTrainer(c);
  Driver d;
  d.overlapped = overlapped;
  d.AddEnv(0, 0);
  d.AddEnv(1, 1);
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  EXPECT_FALSE(d.updates.back().cp_trained);
  EXPECT_EQ(d.updates.back().stage, "no_cp");
  c.variant.mode = "two_stage";
  c.variant.two_stage_rl_iterations = 2;
  c.variant.two_stage_cp_rounds = 2;
  c.variant.multi_task = true;
  auto t2 = MakeTrainer(c);
  Driver d2;
  d2.overlapped = overlapped;
  d2.AddEnv(0, 0);
  d2.AddEnv(1, 1);
  EXPECT_EQ(t2->PolicyStateDim(), 53);
  ASSERT_TRUE(d2.RunIterations(*t2, 1).ok());
  EXPECT_EQ(d2.updates.back().stage, "two_stage_rl");
  EXPECT_FALSE(d2.updates.back().cp_trained);
  ASSERT_TRUE(d2.RunIterations(*t2, 1).ok());
  EXPECT_EQ(d2.updates.back().stage, "two_stage_finetune");
  EXPECT_TRUE(d2.updates.back().cp_trained);
  EXPECT_EQ(d2.updates.back().cp_steps, 2);
  ASSERT_TRUE(d2.RunIterations(*t2, 1).ok());
  EXPECT_FALSE(d2.updates.back().cp_trained);  // frozen CP in stage 3
  EXPECT_EQ(t2->stage(), Stage::kTwoStageFinetune);
  EXPECT_LE(d2.updates.back().policy_lag_max, overlapped ? 1 : 0);
}

// A slot dropped for good (its worker died and no other took it) must not
// hold up later iterations: it stays out of recording until it reports.
TEST_P(TrainerSchedules, SlotDroppedForGoodDoesNotBlockIterations) {
  LearnerConfig c = testing::TinyConfig();
  auto tr = MakeTrainer(c);
  Driver d;
  d.overlapped = GetParam();
  for (int s = 0; s < 3; ++s) d.AddEnv(s, s % 2);
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  for (int k = 0; k < 2; ++k) ASSERT_TRUE(d.Tick(*tr).ok());  // mid-iteration (an update may be in flight)
  tr->DropSlots({2});
  d.envs.erase(2);
  d.msg.erase(2);
  d.waiting.erase(2);
  ASSERT_TRUE(d.RunIterations(*tr, 3).ok());
  EXPECT_EQ(tr->iteration(), 4);
  EXPECT_EQ(d.updates.back().samples, 2 * c.ppo.horizon);
  // It comes back (reassigned): it records again.
  d.AddEnv(2, 0);
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  EXPECT_EQ(d.updates.back().samples, 3 * c.ppo.horizon);
}

INSTANTIATE_TEST_SUITE_P(Trainer, TrainerSchedules, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "overlapped" : "sync"; });

// An episode that began from a demonstration state does not move its
// object's success rate; one that began from the method's reset does.
TEST(Trainer, DemoStartEpisodesLeaveTheSuccessRateAlone) {
  LearnerConfig c = testing::TinyConfig();
  auto tr = MakeTrainer(c);
  Driver d;
  d.AddEnv(0, 0);
  ASSERT_TRUE(d.Tick(*tr).ok());  // the slot's first report: no outcome
  const std::vector<float> before = tr->ObjectSuccessRates();
  EnvStep e = d.msg[0];
  e.done = e.success = e.timeout = true;
  e.has_terminal = true;
  e.terminal = e.now;
  e.from_demo = true;
  StepBatch b;
  b.envs.push_back(e);
  ASSERT_TRUE(tr->Act(b).ok());
  EXPECT_EQ(tr->ObjectSuccessRates(), before);
  b.envs[0].from_demo = false;
  ASSERT_TRUE(tr->Act(b).ok());
  EXPECT_GT(tr->ObjectSuccessRates()[0], before[0]);
}

// success_signal "any_step": an episode that succeeded at some step and not at
// its last counts (also across a checkpoint taken mid-episode); "final_step"
// (the method) counts only the last step.
TEST(Trainer, AnyStepSuccessSignalCountsAnEpisodeThatSucceededOnce) {
  for (const std::string signal : {"final_step", "any_step"}) {
    LearnerConfig c = testing::TinyConfig();
    c.cp_training.success_signal = signal;
    auto tr = MakeTrainer(c);
    Driver d;
    d.AddEnv(0, 0);
    ASSERT_TRUE(d.Tick(*tr).ok());  // the slot's first report: no outcome
    const std::vector<float> before = tr->ObjectSuccessRates();
    StepBatch b;
    b.envs.push_back(d.msg[0]);
    b.envs[0].success = true;  // mid-episode: the goal reached once
    ASSERT_TRUE(tr->Act(b).ok());
    EXPECT_EQ(tr->ObjectSuccessRates(), before) << signal << ": only a finished episode counts";
    const std::string path = Tmp("any_step_" + signal) + "/mid.e2ck";
    ASSERT_TRUE(tr->Save(path).ok());
    auto resumed = MakeTrainer(c);
    ASSERT_TRUE(resumed->Load(path).ok());
    b.envs[0].success = false;
    b.envs[0].done = b.envs[0].timeout = true;  // ... and lost again by the last step
    b.envs[0].has_terminal = true;
    b.envs[0].terminal = b.envs[0].now;
    ASSERT_TRUE(resumed->Act(b).ok());
    if (signal == "any_step") {
      EXPECT_GT(resumed->ObjectSuccessRates()[0], before[0]);
    } else {
      EXPECT_EQ(resumed->ObjectSuccessRates(), before);
    }
    // The next episode starts afresh: a failed one lowers (or keeps) the rate.
    const float after = resumed->ObjectSuccessRates()[0];
    ASSERT_TRUE(resumed->Act(b).ok());
    EXPECT_LE(resumed->ObjectSuccessRates()[0], after) << signal;
    if (signal == "any_step") {
      EXPECT_LT(resumed->ObjectSuccessRates()[0], after);
    }
  }
}

// success_signal "moved": an episode that moved the part by more than
// moved_threshold at some step counts, success or not; one that moved it
// less does not; the other signals ignore the displacement.
TEST(Trainer, MovedSuccessSignalCountsAnEpisodeThatMovedThePart) {
  for (const std::string signal : {"any_step", "moved"}) {
    for (const float moved_by : {0.005f, 0.02f}) {
      LearnerConfig c = testing::TinyConfig();
      c.cp_training.success_signal = signal;
      c.cp_training.moved_threshold = 0.01f;
      auto tr = MakeTrainer(c);
      Driver d;
      d.AddEnv(0, 0);
      ASSERT_TRUE(d.Tick(*tr).ok());
      const std::vector<float> before = tr->ObjectSuccessRates();
      StepBatch b;
      b.envs.push_back(d.msg[0]);
      b.envs[0].part_displacement = moved_by;  // mid-episode
      ASSERT_TRUE(tr->Act(b).ok());
      b.envs[0].part_displacement = 0.f;  // pushed back by the last step
      b.envs[0].done = b.envs[0].timeout = true;
      b.envs[0].has_terminal = true;
      b.envs[0].terminal = b.envs[0].now;
      ASSERT_TRUE(tr->Act(b).ok());
      if (signal == "moved" && moved_by > 0.01f) {
        EXPECT_GT(tr->ObjectSuccessRates()[0], before[0]) << signal << " " << moved_by;
      } else {
        EXPECT_EQ(tr->ObjectSuccessRates(), before) << signal << " " << moved_by;
      }
    }
  }
}

// A resumed server restarts its environments and may assign only some of the
// checkpoint's slots: RestartAllSlots() must keep the success EMAs and must
// not leave the next update waiting for slots that never report again.
TEST(Trainer, RestartAllSlotsKeepsSuccessAndUnblocks) {
  LearnerConfig c = testing::TinyConfig();
  const std::string dir = Tmp("restart");
  auto a = MakeTrainer(c);
  Driver da;
  da.AddEnv(3, 0);
  da.AddEnv(4, 1);
  da.AddEnv(5, 1);
  ASSERT_TRUE(da.RunIterations(*a, 2).ok());
  ASSERT_TRUE(da.Tick(*a).ok());  // mid-iteration: slots 3-5 hold partial segments
  const std::string path = dir + "/mid.e2ck";
  ASSERT_TRUE(a->Save(path).ok());

  auto b = MakeTrainer(c);
  ASSERT_TRUE(b->Load(path).ok());
  const std::vector<float> rates = b->ObjectSuccessRates();
  b->RestartAllSlots();
  EXPECT_EQ(b->ObjectSuccessRates(), rates);
  EXPECT_FALSE(b->ReadyForUpdate());
  // Only slot 4 comes back (one worker); its environment starts afresh.
  Driver db;
  db.AddEnv(4, 1);
  ASSERT_TRUE(db.RunIterations(*b, 1).ok());
  EXPECT_EQ(b->iteration(), 3);
  EXPECT_EQ(db.updates.back().samples, c.ppo.horizon);
}

TEST(Trainer, CheckpointExactResume) {
  LearnerConfig c = testing::TinyConfig();
  const std::string dir = Tmp("resume");
  auto a = MakeTrainer(c);
  Driver da;
  da.AddEnv(3, 0);
  da.AddEnv(4, 1);
  da.AddEnv(5, 1);
  ASSERT_TRUE(da.RunIterations(*a, 3).ok());
  // Save mid-iteration (partial segments included).
  ASSERT_TRUE(da.Tick(*a).ok());
  const std::string path = dir + "/mid.e2ck";
  ASSERT_TRUE(a->Save(path).ok());
  Driver db = da;
  ASSERT_TRUE(da.RunIterations(*a, 4).ok());
  bool any_cp = false;
  for (const auto& u : da.updates) any_cp |= u.cp_trained;
  EXPECT_TRUE(any_cp) << "the run should include CP updates";

  auto b = MakeTrainer(c);
  absl::Status ls = b->Load(path);
  ASSERT_TRUE(ls.ok()) << ls;
  EXPECT_EQ(b->iteration(), 3);
  ExpectContinuationMatches(da, db, *b, 4);
  EXPECT_EQ(a->ObjectSuccessRates(), b->ObjectSuccessRates());
  EXPECT_EQ(a->env_steps(), b->env_steps());
  EXPECT_EQ(*a->ObjectMap(1), *b->ObjectMap(1));

  // A checkpoint from a different catalogue is refused.
  auto other = Trainer::Create(c, testing::ToyObjects(2, 300), testing::ToyFingers(c.observation.finger_points),
                               {"hash_a", "other"});
  ASSERT_TRUE(other.ok());
  EXPECT_EQ((*other)->Load(path).code(), absl::StatusCode::kFailedPrecondition);
}

// A policy-only export keeps what evaluation needs (the same deterministic
// actions after LoadPolicy), drops the training state (it cannot resume) and
// embeds only run-file sections whose names are file names.
TEST(PolicyExport, KeepsTheNetworksAndRefusesToResume) {
  LearnerConfig c = testing::TinyConfig();
  const std::string dir = Tmp("export");
  auto a = MakeTrainer(c);
  Driver d;
  d.AddEnv(3, 0);
  d.AddEnv(4, 1);
  ASSERT_TRUE(d.RunIterations(*a, 3).ok());
  const std::string full = dir + "/full.e2ck", out = dir + "/policy.e2ck";
  ASSERT_TRUE(a->Save(full).ok());
  const Sections extra = {{kRunConfigSection, R"({"task": "push_drawer"})"},
                          {"env_config", "{}"},
                          {"env_config_../../escape", "{}"}};
  auto summary = ExportPolicy(full, out, extra);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->iteration, 3);
  EXPECT_EQ(summary->env_steps, a->env_steps());
  EXPECT_LT(summary->bytes * 2, std::filesystem::file_size(full));
  auto sec = ReadCheckpointFile(out);
  ASSERT_TRUE(sec.ok());
  for (const char* gone : {"buffers", "maps", "slots", "slot_policies", "slot_scripted", "slot_labels"}) EXPECT_EQ(sec->count(gone), 0u) << gone;
  const auto files = EmbeddedRunFiles(*sec);
  EXPECT_EQ(files.size(), 2u);
  EXPECT_EQ(files.count("config.json"), 1u);
  EXPECT_EQ(files.count("env_config.json"), 1u);
  EXPECT_TRUE(EmbeddedRunFiles(*ReadCheckpointFile(full)).empty());

  auto b = MakeTrainer(c);
  absl::Status st = b->Load(out);
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(st.message().find("policy-only export"), std::string::npos) << st;
  ASSERT_TRUE(b->LoadPolicy(out).ok());
  StepBatch ev;
  for (auto& [slot, s] : d.msg) ev.envs.push_back(s);
  auto ra = a->Act(ev, ActMode::kEvaluate), rb = b->Act(ev, ActMode::kEvaluate);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_EQ(ra->actions, rb->actions);
  EXPECT_EQ(b->iteration(), 3);
  // The export's own sections cannot be overridden.
  EXPECT_EQ(ExportPolicy(full, dir + "/x.e2ck", {{"torch", ""}}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ExportPolicy(dir + "/none.e2ck", dir + "/x.e2ck", {}).status().code(), absl::StatusCode::kNotFound);
}

// ppo.eval_weight_ema: the checkpoint keeps a running average of the
// actor-critic that never acts or trains (the run's actions equal those of
// the run without it), and `export-policy --weights average` exports it.
// With beta near 1 the average stays at the first update's weights, so the
// exported policy acts as the plain run did after 1 update, not after 3.
TEST(PolicyExport, AveragedWeightsExportAndNeverAct) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr = c.ppo.lr_max = 3e-3;
  const std::string dir = Tmp("export_average");
  auto run = [&](const LearnerConfig& cfg, int iterations, Driver* d) {
    auto tr = MakeTrainer(cfg);
    d->AddEnv(3, 0);
    d->AddEnv(4, 1);
    EXPECT_TRUE(d->RunIterations(*tr, iterations).ok());
    return tr;
  };
  LearnerConfig e = c;
  e.ppo.eval_weight_ema = 0.999999;
  Driver d1, d3, de;
  auto plain_after_1 = run(c, 1, &d1);
  auto plain_after_3 = run(c, 3, &d3);
  auto averaged = run(e, 3, &de);
  StepBatch ev;
  for (auto& [slot, s] : de.msg) ev.envs.push_back(s);
  auto actions = [&](Trainer& t) {
    auto r = t.Act(ev, ActMode::kEvaluate);
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? r->actions : std::vector<std::array<float, 11>>{};
  };
  EXPECT_EQ(actions(*averaged), actions(*plain_after_3)) << "the average acted or trained";
  const std::string full = dir + "/full.e2ck", avg = dir + "/average.e2ck", latest = dir + "/latest.e2ck";
  ASSERT_TRUE(averaged->Save(full).ok());
  ASSERT_TRUE(ExportPolicy(full, latest, {}).ok());
  auto exported = ExportPolicy(full, avg, {}, ExportWeights::kAverage);
  ASSERT_TRUE(exported.ok()) << exported.status();
  auto sec = ReadCheckpointFile(avg);
  ASSERT_TRUE(sec.ok());
  EXPECT_NE(sec->at("meta").find("\"policy_weights\":\"average\""), std::string::npos) << sec->at("meta");
  auto from_avg = MakeTrainer(e), from_latest = MakeTrainer(e);
  ASSERT_TRUE(from_avg->LoadPolicy(avg).ok());
  ASSERT_TRUE(from_latest->LoadPolicy(latest).ok());
  const auto a_avg = actions(*from_avg), a_1 = actions(*plain_after_1), a_3 = actions(*plain_after_3);
  EXPECT_EQ(actions(*from_latest), a_3);
  ASSERT_EQ(a_avg.size(), a_1.size());
  double to_1 = 0, to_3 = 0;
  for (size_t i = 0; i < a_avg.size(); ++i)
    for (size_t k = 0; k < a_avg[i].size(); ++k) {
      to_1 = std::max(to_1, static_cast<double>(std::abs(a_avg[i][k] - a_1[i][k])));
      to_3 = std::max(to_3, static_cast<double>(std::abs(a_avg[i][k] - a_3[i][k])));
    }
  EXPECT_LT(to_1, 1e-3);
  EXPECT_GT(to_3, 1e-2) << "the averaged export is the latest policy";
  // The average is an output only: the run resumes with the option off or on.
  auto off = MakeTrainer(c), on = MakeTrainer(e);
  EXPECT_TRUE(off->Load(full).ok());
  EXPECT_TRUE(on->Load(full).ok());
  // No average to export: named errors.
  ASSERT_TRUE(plain_after_3->Save(dir + "/plain.e2ck").ok());
  auto none = ExportPolicy(dir + "/plain.e2ck", dir + "/x.e2ck", {}, ExportWeights::kAverage);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(none.status().message().find("eval_weight_ema"), std::string::npos) << none.status();
  auto twice = ExportPolicy(avg, dir + "/x.e2ck", {}, ExportWeights::kAverage);
  EXPECT_EQ(twice.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(twice.status().message().find("policy-only export"), std::string::npos) << twice.status();
  nlohmann::json j = c.ToJson();
  j["ppo"]["eval_weight_ema"] = 1.0;
  auto refused = LearnerConfig::FromJson(j);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("eval_weight_ema"), std::string::npos) << refused.status();
}

TEST(Trainer, CorruptedAndTruncatedCheckpointsAreSkipped) {
  LearnerConfig c = testing::TinyConfig();
  c.checkpoint.keep_last = 3;
  const std::string dir = Tmp("corrupt");
  auto a = MakeTrainer(c);
  Driver d;
  d.AddEnv(0, 0);
  std::vector<std::string> files;
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(d.RunIterations(*a, 1).ok());
    auto p = a->SaveToDirectory(dir);
    ASSERT_TRUE(p.ok()) << p.status();
    files.push_back(*p);
  }
  EXPECT_EQ(ListCheckpoints(dir).size(), 3u);  // last K kept
  EXPECT_FALSE(std::filesystem::exists(files[0]));
  // Truncate the newest, flip a byte in the second newest.
  std::filesystem::resize_file(files[3], std::filesystem::file_size(files[3]) / 2);
  {
    std::fstream f(files[2], std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    char ch = 0;
    f.read(&ch, 1);
    f.seekp(100);
    ch ^= 0x5a;
    f.write(&ch, 1);
  }
  auto rd = ReadCheckpointFile(files[3]);
  ASSERT_FALSE(rd.ok());
  EXPECT_NE(rd.status().message().find("truncated"), std::string::npos) << rd.status();
  rd = ReadCheckpointFile(files[2]);
  ASSERT_FALSE(rd.ok());
  EXPECT_NE(rd.status().message().find("checksum"), std::string::npos) << rd.status();
  auto b = MakeTrainer(c);
  auto rep = b->LoadLatest(dir);
  ASSERT_TRUE(rep.ok()) << rep.status();
  EXPECT_EQ(rep->path, files[1]);
  EXPECT_EQ(rep->skipped.size(), 2u);
  EXPECT_EQ(b->iteration(), 2);
  // An intact file of another configuration: an error, not a fresh start.
  LearnerConfig other = c;
  other.ppo.gamma = 0.5f;
  auto o = MakeTrainer(other);
  const absl::Status mismatch = o->LoadLatest(dir).status();
  EXPECT_EQ(mismatch.code(), absl::StatusCode::kFailedPrecondition) << mismatch;
  EXPECT_NE(mismatch.message().find("another configuration"), std::string::npos) << mismatch;
  std::filesystem::remove(files[1]);
  EXPECT_EQ(b->LoadLatest(dir).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
// The overlapped schedule: the first update equals the synchronous one (same
// snapshot); the samples acted while it runs carry the old version, and the
// next update takes each sample's ratio against the policy that acted: 1 at
// the first minibatch for samples of the policy being trained, not 1 for the
// lagged ones (a wrong bookkeeping would make both 1, or both differ).
TEST(Trainer, OverlappedUpdateTrainsEachSampleAgainstItsBehaviourPolicy) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.horizon = 8;
  c.ppo.minibatches = 1;
  c.ppo.adaptive_kl = false;
  c.ppo.lr = 3e-3;
  auto sync = MakeTrainer(c);
  auto over = MakeTrainer(c);
  Driver ds, dov;
  for (Driver* d : {&ds, &dov})
    for (int s = 0; s < 3; ++s) d->AddEnv(s, s % 2);
  dov.overlapped = true;
  dov.finish_after = 3;
  ASSERT_TRUE(ds.RunIterations(*sync, 1).ok());
  // Overlapped: collect one horizon, start the update, act while it runs.
  for (int k = 0; k < 100 && !over->UpdateInFlight(); ++k) ASSERT_TRUE(dov.Tick(*over).ok());
  ASSERT_TRUE(over->UpdateInFlight());
  EXPECT_FALSE(over->ReadyForUpdate());
  EXPECT_EQ(over->Update().status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(over->StartUpdate().status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(over->iteration(), 0);
  EXPECT_EQ(over->Load("/nonexistent").code(), absl::StatusCode::kNotFound);  // file checked first
  ASSERT_TRUE(dov.RunIterations(*over, 1).ok());
  ASSERT_EQ(dov.updates.size(), 1u);
  const UpdateStats& a = ds.updates[0];
  const UpdateStats& b = dov.updates[0];
  EXPECT_EQ(a.policy_loss, b.policy_loss);
  EXPECT_EQ(a.value_loss, b.value_loss);
  EXPECT_EQ(a.kl, b.kl);
  EXPECT_EQ(b.policy_lag_max, 0);
  EXPECT_EQ(b.first_ratio_dev_lagged, -1);
  EXPECT_LT(b.first_ratio_dev_current, 1e-5);
  // Second update: the first 4 transitions of each slot (the released one and
  // the three ticks before the finish) were acted by policy 0.
  ASSERT_TRUE(dov.RunIterations(*over, 1).ok());
  const UpdateStats& u2 = dov.updates[1];
  EXPECT_EQ(u2.policy_lag_max, 1);
  EXPECT_NEAR(u2.policy_lag_mean, 4.0 / 8.0, 1e-9);
  EXPECT_GE(u2.first_ratio_dev_current, 0);
  EXPECT_LT(u2.first_ratio_dev_current, 1e-5);
  EXPECT_GT(u2.first_ratio_dev_lagged, 1e-4);
  EXPECT_EQ(over->iteration(), 2);
  EXPECT_EQ(over->env_steps(), 2 * 3 * 8 + 3 * 3);  // + the three ticks acted while update 2 ran
}

// Save with an update in flight waits for it and commits it; FinishUpdate
// then returns its statistics, and the checkpoint holds the new policy.
TEST(Trainer, OverlappedSaveCommitsTheUpdateInFlight) {
  LearnerConfig c = testing::TinyConfig();
  const std::string dir = Tmp("overlap_save");
  auto tr = MakeTrainer(c);
  Driver d;
  d.overlapped = true;
  d.finish_after = 1000;  // only Save finishes it
  d.AddEnv(0, 0);
  d.AddEnv(1, 1);
  for (int k = 0; k < 100 && !tr->UpdateInFlight(); ++k) ASSERT_TRUE(d.Tick(*tr).ok());
  ASSERT_TRUE(tr->UpdateInFlight());
  ASSERT_TRUE(d.Tick(*tr).ok());  // acts with policy 0 meanwhile
  ASSERT_TRUE(tr->Save(dir + "/a.e2ck").ok());
  EXPECT_EQ(tr->iteration(), 1);
  EXPECT_TRUE(tr->UpdateFinished());
  auto u = tr->FinishUpdate();
  ASSERT_TRUE(u.ok()) << u.status();
  EXPECT_EQ(u->stats.iteration, 1);
  EXPECT_FALSE(tr->UpdateInFlight());
  EXPECT_EQ(tr->FinishUpdate().status().code(), absl::StatusCode::kFailedPrecondition);
  auto b = MakeTrainer(c);
  ASSERT_TRUE(b->Load(dir + "/a.e2ck").ok());
  EXPECT_EQ(b->iteration(), 1);
  EXPECT_EQ(*tr->ObjectMap(0), *b->ObjectMap(0));
}

// Found by ThreadSanitizer (bench/tsan/run_tsan.sh): the hub's update-done
// callback could still be running on the update thread when the hub, which
// it refers to, was destroyed. Replacing the callback must wait for a call in
// progress: here the callback takes 300 ms, and SetUpdateDoneCallback(null),
// made while it runs, may return only after it.
TEST(Trainer, ReplacingTheUpdateDoneCallbackWaitsForACallInProgress) {
  LearnerConfig c = testing::TinyConfig();
  auto tr = MakeTrainer(c);
  std::atomic<int> running{0}, calls{0};
  tr->SetUpdateDoneCallback([&] {
    running = 1;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    calls++;
    running = 0;
  });
  Driver d;
  d.overlapped = true;
  d.finish_after = 1000;  // the driver does not finish it
  d.AddEnv(0, 0);
  for (int k = 0; k < 100 && !tr->UpdateInFlight(); ++k) ASSERT_TRUE(d.Tick(*tr).ok());
  ASSERT_TRUE(tr->UpdateInFlight());
  for (int k = 0; k < 2000 && running == 0; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(running, 1) << "the callback did not start";
  tr->SetUpdateDoneCallback(nullptr);
  EXPECT_EQ(running, 0) << "SetUpdateDoneCallback returned while the old callback ran";
  EXPECT_EQ(calls, 1);
  ASSERT_TRUE(tr->FinishUpdate().ok());
}

// A run of the overlapped schedule saved between updates, with segments that
// mix two policy versions, continues bit for bit after a load.
TEST(Trainer, OverlappedCheckpointResumesExactly) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.horizon = 6;
  const std::string dir = Tmp("overlap_resume");
  auto a = MakeTrainer(c);
  Driver da;
  da.overlapped = true;
  da.finish_after = 2;
  da.AddEnv(3, 0);
  da.AddEnv(4, 1);
  ASSERT_TRUE(da.RunIterations(*a, 2).ok());
  ASSERT_FALSE(a->UpdateInFlight());
  ASSERT_TRUE(da.Tick(*a).ok());
  ASSERT_FALSE(a->UpdateInFlight());
  const std::string path = dir + "/mid.e2ck";
  ASSERT_TRUE(a->Save(path).ok());
  Driver db = da;
  ASSERT_TRUE(da.RunIterations(*a, 3).ok());
  EXPECT_EQ(da.updates.back().policy_lag_max, 1);
  auto b = MakeTrainer(c);
  ASSERT_TRUE(b->Load(path).ok());
  ExpectContinuationMatches(da, db, *b, 3);
  EXPECT_EQ(a->env_steps(), b->env_steps());
}

}  // namespace e2eaff::learner

namespace e2eaff::learner {
namespace {

// The progress dim reaches the policy: a warm start with the replay and PPO
// run on the wider state, and evaluation depends on the step counter.
TEST(Trainer, EpisodeProgressIsAPolicyInput) {
  LearnerConfig c = testing::TinyConfig();
  c.observation.episode_progress_steps = 16;
  c.variant.warm_start_iterations = 2;
  c.variant.demo_replay_capacity = 64;
  auto tr = MakeTrainer(c);
  ASSERT_TRUE(tr);
  EXPECT_EQ(tr->PolicyStateDim(), 50);
  Driver d = ScriptedDriver({0, 1});
  ASSERT_TRUE(d.RunIterations(*tr, 4).ok());
  StepBatch ev;
  EnvStep es = d.msg[0];
  es.slot = 500;
  es.now.episode_step = 0;
  ev.envs.push_back(es);
  es.slot = 501;
  es.now.episode_step = 12;
  ev.envs.push_back(es);
  auto r = tr->Act(ev, ActMode::kEvaluate);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NE(r->actions[0], r->actions[1]) << "the step counter does not reach the policy";
}

// The scripted warm start: while ScriptedActing(), the applied (scripted)
// actions are what the transitions record and what the actor clones; PPO
// takes over at warm_start_iterations; a checkpoint taken mid-iteration of
// the warm start resumes bit for bit.
TEST(Trainer, ScriptedWarmStartClonesTheAppliedActionsAndResumes) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr_max = 3e-3;
  c.ppo.lr = 3e-3;
  c.variant.warm_start_iterations = 8;
  c.variant.warm_start_epochs = 4;
  auto tr = MakeTrainer(c);
  Driver d = ScriptedDriver({0, 1});
  auto mean_error = [&](Trainer& t) { return MeanErrorTo(t, d, kScriptAction); };
  EXPECT_TRUE(tr->ScriptedActing());
  const double before = mean_error(*tr);
  ASSERT_TRUE(d.RunIterations(*tr, 3).ok());
  ASSERT_TRUE(d.Tick(*tr).ok());  // mid-iteration: the open segments hold scripted rows
  const std::string path = Tmp("warm_start") + "/mid.e2ck";
  ASSERT_TRUE(tr->Save(path).ok());
  Driver resumed = d;
  ASSERT_TRUE(d.RunIterations(*tr, 5).ok());
  EXPECT_FALSE(tr->ScriptedActing());
  ASSERT_EQ(d.updates.size(), 8u);
  for (const auto& u : d.updates) EXPECT_EQ(u.scripted_samples, u.samples);
  EXPECT_LT(d.updates.back().bc_loss, d.updates.front().bc_loss);
  const double after = mean_error(*tr);
  EXPECT_LT(after, 0.25 * before) << "before " << before << ", after " << after;

  auto b = MakeTrainer(c);
  ASSERT_TRUE(b->Load(path).ok());
  ExpectContinuationMatches(d, resumed, *b, 5);

  // A file written before a configuration key existed (here: its config
  // section without warm_start_dagger) loads, the key at its default.
  {
    auto sec = ReadCheckpointFile(path);
    ASSERT_TRUE(sec.ok()) << sec.status();
    nlohmann::json fc = nlohmann::json::parse((*sec)["config"]);
    ASSERT_TRUE(fc["variant"].contains("warm_start_dagger"));
    fc["variant"].erase("warm_start_dagger");
    (*sec)["config"] = fc.dump();
    const std::string older = Tmp("warm_start") + "/older.e2ck";
    ASSERT_TRUE(WriteCheckpointFile(older, *sec).ok());
    auto o = MakeTrainer(c);
    EXPECT_TRUE(o->Load(older).ok()) << o->Load(older);
  }
  // DAgger's schedule: the share of scripted steps that apply the script.
  EXPECT_EQ(tr->ScriptAppliedShare(), 0.f);  // after the warm start: labels only, if any (bc_aux_coef)
  LearnerConfig cd = c;
  cd.variant.warm_start_dagger = true;
  auto dagger = MakeTrainer(cd);
  EXPECT_EQ(dagger->ScriptAppliedShare(), 1.f);
  Driver dd;
  dd.script = d.script;
  dd.AddEnv(0, 0);
  ASSERT_TRUE(dd.RunIterations(*dagger, 2).ok());
  EXPECT_FLOAT_EQ(dagger->ScriptAppliedShare(), 0.75f);
  // After the warm start the policy's own actions are recorded and PPO runs.
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  EXPECT_EQ(d.updates.back().scripted_samples, 0);
  // An applied action outside [-1, 1] is refused, naming the field.
  StepBatch bad;
  bad.envs.push_back(d.msg[0]);
  bad.envs[0].has_scripted_action = true;
  bad.envs[0].scripted_action[3] = std::nanf("");
  auto r = tr->Act(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("scripted_action[3]"), std::string::npos) << r.status();
}

// variant.handoff_lr: PPO's first update after the warm start runs on a
// fresh optimiser at that lr; a file from before the handoff may be resumed
// with another value (it has had no effect yet), one from after may not.
TEST(Trainer, HandoffLrRestartsTheOptimiserAtTheFirstPpoUpdate) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr = c.ppo.lr_max = 3e-3;
  c.variant.warm_start_iterations = 2;
  const double steps_bound = std::pow(c.ppo.lr_factor, c.ppo.minibatches * c.ppo.epochs);
  auto first_ppo_lr = [&](const LearnerConfig& cfg, const std::string& save_at_2, const std::string& save_at_3) {
    auto tr = MakeTrainer(cfg);
    Driver d = ScriptedDriver({0});
    EXPECT_TRUE(d.RunIterations(*tr, 2).ok());
    if (!save_at_2.empty()) {
      EXPECT_TRUE(tr->Save(save_at_2).ok());
    }
    EXPECT_TRUE(d.RunIterations(*tr, 1).ok());
    if (!save_at_3.empty()) {
      EXPECT_TRUE(tr->Save(save_at_3).ok());
    }
    EXPECT_EQ(d.updates.back().scripted_samples, 0);
    return d.updates.back().lr;
  };
  EXPECT_GE(first_ppo_lr(c, "", ""), c.ppo.lr / steps_bound);
  LearnerConfig h = c;
  h.variant.handoff_lr = 1e-7;
  const std::string dir = Tmp("handoff");
  EXPECT_LE(first_ppo_lr(h, dir + "/at2.e2ck", dir + "/at3.e2ck"), h.variant.handoff_lr * steps_bound);
  // warm_start_final_lr: the cloning's lr falls from ppo.lr to it by the
  // warm start's last update (BC steps do not move the KL-adaptive lr).
  {
    LearnerConfig dec = c;
    dec.variant.warm_start_final_lr = 3e-5;
    auto t = MakeTrainer(dec);
    Driver dd = ScriptedDriver({0});
    ASSERT_TRUE(dd.RunIterations(*t, 2).ok());
    ASSERT_EQ(dd.updates.size(), 2u);
    EXPECT_DOUBLE_EQ(dd.updates[0].lr, c.ppo.lr);
    EXPECT_NEAR(dd.updates[1].lr, 3e-5, 1e-12);
  }
  LearnerConfig other = h;
  other.variant.handoff_lr = 2e-7;
  auto o = MakeTrainer(other);
  EXPECT_TRUE(o->Load(dir + "/at2.e2ck").ok());
  absl::Status late = o->Load(dir + "/at3.e2ck");
  EXPECT_EQ(late.code(), absl::StatusCode::kFailedPrecondition) << late;
}

// ppo.reward_scale and actor_critic.critic_backbone_grad may change in a
// fork at the warm start's end (not later). The fork converts the critic and
// the stored segment to the new reward units, so PPO's first update sees
// the same normalised advantages and a value loss k^2 times the unscaled
// fork's. With the critic detached from the backbone and no gradient
// clipping, the actor's update depends on the advantages alone: both forks
// then act the same.
TEST(Trainer, RewardScaleForkConvertsTheCriticToTheNewUnits) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.minibatches = 1;  // one step per update: its losses are those before it
  c.ppo.epochs = 1;
  c.ppo.max_grad_norm = 1e9f;
  c.variant.warm_start_iterations = 2;
  auto tr = MakeTrainer(c);
  Driver d = ScriptedDriver({0, 1});
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  ASSERT_TRUE(d.Tick(*tr).ok());  // the open segment holds rewards and values
  const std::string dir = Tmp("reward_scale");
  ASSERT_TRUE(tr->Save(dir + "/at2.e2ck").ok());
  const Driver at2 = d;
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  ASSERT_TRUE(tr->Save(dir + "/at3.e2ck").ok());

  const float k = 0.01f;
  auto fork = [&](float scale) {
    LearnerConfig cf = c;
    cf.actor_critic.critic_backbone_grad = false;
    cf.ppo.reward_scale = scale;
    auto t = MakeTrainer(cf);
    EXPECT_TRUE(t->Load(dir + "/at2.e2ck").ok());
    Driver df = at2;
    EXPECT_TRUE(df.RunIterations(*t, 1).ok());
    EXPECT_EQ(df.updates.back().scripted_samples, 0);
    const size_t acted = df.log.size();
    EXPECT_TRUE(df.Tick(*t).ok());  // actions of the updated policy
    return std::make_pair(df.updates.back(), std::vector<float>(df.log.begin() + acted, df.log.end()));
  };
  const auto [one, acts_one] = fork(1.f);
  const auto [scaled, acts_scaled] = fork(k);
  EXPECT_GT(one.value_loss, 0.0);
  EXPECT_NEAR(scaled.value_loss, k * k * one.value_loss, 1e-3 * k * k * one.value_loss);
  EXPECT_NEAR(scaled.mean_reward, one.mean_reward, 1e-4 * std::abs(one.mean_reward) + 1e-6);  // reported unscaled
  ASSERT_EQ(acts_one.size(), acts_scaled.size());
  ASSERT_FALSE(acts_one.empty());
  for (size_t i = 0; i < acts_one.size(); ++i) EXPECT_NEAR(acts_scaled[i], acts_one[i], 1e-4) << i;

  // After PPO's first update the critic's settings are fixed for the run.
  LearnerConfig cs = c;
  cs.ppo.reward_scale = k;
  absl::Status late = MakeTrainer(cs)->Load(dir + "/at3.e2ck");
  EXPECT_EQ(late.code(), absl::StatusCode::kFailedPrecondition) << late;
  EXPECT_NE(late.message().find("ppo"), std::string::npos) << late;
}

// actor_critic.value_norm: the critic learns returns normalised by their
// running moments, so its loss stays O(1) however large the returns are
// (here 1000 times the toy's), while the plain critic's grows with their
// square; the moments are checkpointed, and a resumed run continues exactly.
TEST(Trainer, ValueNormKeepsTheCriticLossUnitFreeAndResumes) {
  auto run = [](bool value_norm, Driver* d, std::unique_ptr<Trainer>* out) {
    LearnerConfig c = testing::TinyConfig();
    c.ppo.reward_scale = 1000.f;
    c.actor_critic.value_norm = value_norm;
    auto t = MakeTrainer(c);
    d->AddEnv(0, 0);
    d->AddEnv(1, 1);
    EXPECT_TRUE(d->RunIterations(*t, 3).ok());
    *out = std::move(t);
    return c;
  };
  Driver plain_d, norm_d;
  std::unique_ptr<Trainer> plain, norm;
  run(false, &plain_d, &plain);
  const LearnerConfig c = run(true, &norm_d, &norm);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(plain_d.updates[i].value_norm_std, 1.0);
    EXPECT_GT(norm_d.updates[i].value_norm_std, 1.0) << i;
    EXPECT_LT(norm_d.updates[i].value_loss, 10.0) << i;
    EXPECT_GT(plain_d.updates[i].value_loss, 100.0 * norm_d.updates[i].value_loss) << i;
  }
  ASSERT_TRUE(norm_d.Tick(*norm).ok());
  const std::string path = Tmp("value_norm") + "/mid.e2ck";
  ASSERT_TRUE(norm->Save(path).ok());
  Driver at_save = norm_d;
  ASSERT_TRUE(norm_d.RunIterations(*norm, 2).ok());
  auto loaded = MakeTrainer(c);
  ASSERT_TRUE(loaded->Load(path).ok());
  ExpectContinuationMatches(norm_d, at_save, *loaded, 2);
}

// UpdateStats::mean_reward is the task's reward per transition: not PPO's
// rewards, which add gamma V(s_T) at every timeout (the toy times out every
// 12 steps, every third segment of 4).
TEST(Trainer, MeanRewardIsTheTaskRewardWithoutTimeoutBootstraps) {
  LearnerConfig c = testing::TinyConfig();
  c.reward.mpr_coef = 0.f;
  c.ppo.reward_scale = 10.f;
  auto tr = MakeTrainer(c);
  Driver d;
  d.constant_reward = 0.5f;
  d.AddEnv(0, 0);
  d.AddEnv(1, 1);
  ASSERT_TRUE(d.RunIterations(*tr, 6).ok());
  ASSERT_EQ(d.updates.size(), 6u);
  for (const UpdateStats& u : d.updates) {
    EXPECT_GT(std::abs(u.value_loss), 0.0);
    EXPECT_NEAR(u.mean_reward, 0.5, 1e-6) << u.iteration;
  }
}

// variant.handoff_critic_iterations: after the warm start the critic alone
// learns for K iterations (the actor's deterministic actions do not change),
// then PPO starts, on handoff_lr's fresh optimiser. A fork at the warm
// start's end may set another initial std (the log-std behaviour cloning
// left untouched).
TEST(Trainer, HandoffCriticIterationsTrainOnlyTheCriticFirst) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr = c.ppo.lr_max = 3e-3;
  c.variant.warm_start_iterations = 2;
  c.variant.handoff_critic_iterations = 2;
  c.variant.handoff_lr = 1e-4;
  auto tr = MakeTrainer(c);
  Driver d = ScriptedDriver({0, 1});
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  const std::string path = Tmp("handoff_critic") + "/at2.e2ck";
  ASSERT_TRUE(tr->Save(path).ok());
  const Driver at2 = d;
  const double cloned = MeanErrorTo(*tr, at2, kScriptAction);  // on at2's observations throughout
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  ASSERT_EQ(d.updates.size(), 4u);
  for (int i : {2, 3}) {
    EXPECT_EQ(d.updates[i].scripted_samples, 0);
    EXPECT_GT(d.updates[i].value_loss, 0.0);
    EXPECT_DOUBLE_EQ(d.updates[i].lr, c.ppo.lr);  // the actor does not move: KL 0, lr kept
  }
  EXPECT_EQ(MeanErrorTo(*tr, at2, kScriptAction), cloned);
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  EXPECT_NE(MeanErrorTo(*tr, at2, kScriptAction), cloned);
  const double steps_bound = std::pow(c.ppo.lr_factor, c.ppo.minibatches * c.ppo.epochs);
  EXPECT_LE(d.updates.back().lr, c.variant.handoff_lr * steps_bound);

  // handoff_minibatches / _epochs = 1: the cloning keeps ppo's split (its
  // updates equal the run above), PPO after it takes one step per iteration
  // and, with KL 0 before that step, keeps handoff_lr.
  {
    LearnerConfig one = c;
    one.variant.handoff_minibatches = 1;
    one.variant.handoff_epochs = 1;
    auto t = MakeTrainer(one);
    Driver d1 = ScriptedDriver({0, 1});
    ASSERT_TRUE(d1.RunIterations(*t, 6).ok());
    for (int i : {0, 1}) EXPECT_EQ(d1.updates[i].bc_loss, d.updates[i].bc_loss) << i;
    for (int i : {4, 5}) EXPECT_DOUBLE_EQ(d1.updates[i].lr, one.variant.handoff_lr) << i;
  }

  LearnerConfig narrow = c;
  narrow.actor_critic.init_log_std = -1.f;
  auto f = MakeTrainer(narrow);
  ASSERT_TRUE(f->Load(path).ok());
  Driver df = at2;
  ASSERT_TRUE(df.RunIterations(*f, 1).ok());
  const double kHalfLog2PiE = 0.5 + 0.5 * std::log(2.0 * M_PI);
  EXPECT_NEAR(df.updates.back().entropy, 11 * (kHalfLog2PiE - 1.0), 1e-5);
}

// variant.demo_replay_capacity: the warm start's scripted samples fill the
// replay (up to its capacity), PPO's updates after it train replayed rows
// (their squared error to the script's action is reported), and the replay
// is in the checkpoint: a resumed trainer continues with it.
TEST(Trainer, DemoReplayKeepsTheWarmStartsSamplesForPpo) {
  LearnerConfig c = testing::TinyConfig();
  c.variant.warm_start_iterations = 2;
  c.variant.demo_replay_capacity = 6;
  c.variant.demo_replay_batch = 2;
  auto tr = MakeTrainer(c);
  Driver d = ScriptedDriver({0, 0});
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  EXPECT_EQ(d.updates[0].demo_replay_size, 6);  // 2 envs x 4 steps offered, 6 kept
  EXPECT_EQ(d.updates[1].demo_samples, 0);      // the warm start itself clones its batch
  ASSERT_TRUE(d.RunIterations(*tr, 1).ok());
  const UpdateStats& ppo = d.updates.back();
  EXPECT_EQ(ppo.scripted_samples, 0);
  EXPECT_EQ(ppo.demo_samples, c.variant.demo_replay_batch * c.ppo.epochs * c.ppo.minibatches);
  EXPECT_GT(ppo.demo_loss, 0);
  const std::string path = Tmp("demo_replay") + "/at3.e2ck";
  ASSERT_TRUE(tr->Save(path).ok());
  auto b = MakeTrainer(c);
  ASSERT_TRUE(b->Load(path).ok());
  Driver db = d;
  ASSERT_TRUE(db.RunIterations(*b, 1).ok());
  EXPECT_EQ(db.updates.back().demo_replay_size, 6);
  EXPECT_GT(db.updates.back().demo_samples, 0);
  // Without a warm start there is nothing to replay: refused, naming the key.
  nlohmann::json bad = testing::TinyConfig().ToJson();
  bad["variant"]["demo_replay_capacity"] = 4;
  auto parsed = LearnerConfig::FromJson(bad);
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(parsed.status().message().find("demo_replay_capacity"), std::string::npos) << parsed.status();
}

// variant.warm_start_replay_batch: the warm start's cloning steps also
// train rows drawn from the replay (the whole demonstration set so far),
// counted and weighed like PPO's replayed rows; the option needs the replay.
TEST(Trainer, WarmStartClonesFromTheReplayWhenAsked) {
  LearnerConfig c = testing::TinyConfig();
  c.variant.warm_start_iterations = 2;
  c.variant.warm_start_epochs = 3;
  c.variant.demo_replay_capacity = 6;
  c.variant.warm_start_replay_batch = 2;
  auto tr = MakeTrainer(c);
  Driver d = ScriptedDriver({0, 0});
  ASSERT_TRUE(d.RunIterations(*tr, 2).ok());
  for (const UpdateStats& u : d.updates) {
    EXPECT_GT(u.scripted_samples, 0);
    EXPECT_EQ(u.demo_samples, c.variant.warm_start_replay_batch * c.variant.warm_start_epochs * c.ppo.minibatches);
    EXPECT_GT(u.demo_loss, 0);
  }
  // The replayed rows change what is learned: a warm start without them ends elsewhere.
  LearnerConfig plain = c;
  plain.variant.warm_start_replay_batch = 0;
  auto tp = MakeTrainer(plain);
  Driver dp = ScriptedDriver({0, 0});
  ASSERT_TRUE(dp.RunIterations(*tp, 2).ok());
  EXPECT_EQ(dp.updates.back().demo_samples, 0);
  EXPECT_NE(dp.updates.back().bc_loss, d.updates.back().bc_loss);
  nlohmann::json bad = c.ToJson();
  bad["variant"].erase("demo_replay_capacity");
  bad["variant"]["warm_start_replay_batch"] = 2;
  auto parsed = LearnerConfig::FromJson(bad);
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(parsed.status().message().find("warm_start_replay_batch"), std::string::npos) << parsed.status();
}

// variant.warm_start_weight_ema: the networks PPO starts from are the
// average of the warm start's updates. With tau near 1 the average stays at
// its start, the first update's parameters, so after a 3-iteration warm start
// the policy acts as the plain run did after 1 (and not as after 3); a run
// saved mid warm start, average included, continues bit for bit.
TEST(Trainer, WarmStartWeightAverageIsWhatPpoStartsFrom) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr = c.ppo.lr_max = 3e-3;
  c.variant.warm_start_iterations = 3;
  auto run = [&](const LearnerConfig& cfg, int iterations, Driver* d) {
    auto tr = MakeTrainer(cfg);
    *d = ScriptedDriver({0});
    EXPECT_TRUE(d->RunIterations(*tr, iterations).ok());
    return tr;
  };
  Driver d1, d3;
  auto plain_after_1 = run(c, 1, &d1);
  auto plain_after_3 = run(c, 3, &d3);
  LearnerConfig e = c;
  e.variant.warm_start_weight_ema = 0.999999;
  Driver de;
  auto averaged = run(e, 3, &de);
  // The same observations for all three policies: those of the averaged run.
  const double err_avg = MeanErrorTo(*averaged, de, kScriptAction);
  const double err_1 = MeanErrorTo(*plain_after_1, de, kScriptAction);
  const double err_3 = MeanErrorTo(*plain_after_3, de, kScriptAction);
  EXPECT_NEAR(err_avg, err_1, 1e-4 * err_1) << "after 3: " << err_3;
  EXPECT_GT(std::abs(err_avg - err_3), 1e-3 * err_1) << "the average equals the last update";
  // Saved after the second warm-start update (the average is in the file).
  LearnerConfig m = c;
  m.variant.warm_start_weight_ema = 0.5;
  Driver dm = ScriptedDriver({0});
  auto t = MakeTrainer(m);
  ASSERT_TRUE(dm.RunIterations(*t, 2).ok());
  const std::string path = Tmp("weight_ema") + "/mid.e2ck";
  ASSERT_TRUE(t->Save(path).ok());
  ASSERT_TRUE(ReadCheckpointFile(path).ok());
  Driver resumed = dm;
  ASSERT_TRUE(dm.RunIterations(*t, 3).ok());
  auto b = MakeTrainer(m);
  ASSERT_TRUE(b->Load(path).ok());
  ExpectContinuationMatches(dm, resumed, *b, 3);
  // Without a warm start the option is refused, naming it.
  nlohmann::json j = c.ToJson();
  j["variant"]["warm_start_iterations"] = 0;
  j["variant"]["warm_start_weight_ema"] = 0.9;
  auto refused = LearnerConfig::FromJson(j);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("warm_start_weight_ema"), std::string::npos) << refused.status();
}

// variant.bc_aux_coef: after the warm start the workers label without
// applying; PPO trains the policy's own actions plus the auxiliary BC term,
// which pulls the mean toward the labels (compared with the same run
// without it), and a run resumed mid-iteration with labels in its rollout
// storage continues bit for bit.
TEST(Trainer, AuxiliaryBcLabelsPullPpoTowardTheScriptAndResume) {
  LearnerConfig c = testing::TinyConfig();
  c.ppo.lr = c.ppo.lr_max = 3e-3;
  c.variant.warm_start_iterations = 1;
  auto run = [&](const LearnerConfig& cfg, Driver* d, std::unique_ptr<Trainer>* out) {
    auto tr = MakeTrainer(cfg);
    *d = ScriptedDriver({0, 1});
    EXPECT_TRUE(d->RunIterations(*tr, 1).ok());
    EXPECT_EQ(tr->ScriptedActing(), cfg.variant.bc_aux_coef > 0);
    EXPECT_EQ(tr->ScriptAppliedShare(), 0.f);
    EXPECT_TRUE(d->RunIterations(*tr, 6).ok());
    *out = std::move(tr);
  };
  LearnerConfig aux = c;
  aux.variant.bc_aux_coef = 4.f;
  Driver plain_d, aux_d;
  std::unique_ptr<Trainer> plain_t, aux_t;
  run(c, &plain_d, &plain_t);
  run(aux, &aux_d, &aux_t);
  ASSERT_EQ(aux_d.updates.size(), 7u);
  for (size_t i = 1; i < aux_d.updates.size(); ++i) {
    EXPECT_EQ(aux_d.updates[i].scripted_samples, 0) << i;
    EXPECT_EQ(aux_d.updates[i].labelled_samples, aux_d.updates[i].samples) << i;
    EXPECT_EQ(plain_d.updates[i].labelled_samples, 0) << i;
  }
  EXPECT_LT(aux_d.updates.back().bc_aux_loss, aux_d.updates[1].bc_aux_loss);
  EXPECT_LT(MeanErrorTo(*aux_t, aux_d, kScriptAction), 0.5 * MeanErrorTo(*plain_t, plain_d, kScriptAction));

  ASSERT_TRUE(aux_d.Tick(*aux_t).ok());  // mid-iteration: open segments hold labelled rows
  const std::string path = Tmp("bc_aux") + "/mid.e2ck";
  ASSERT_TRUE(aux_t->Save(path).ok());
  Driver resumed = aux_d;
  ASSERT_TRUE(aux_d.RunIterations(*aux_t, 2).ok());
  auto b = MakeTrainer(aux);
  ASSERT_TRUE(b->Load(path).ok());
  ExpectContinuationMatches(aux_d, resumed, *b, 2);
  // A file from before the labels existed (no slot_labels section) loads, unlabelled.
  auto sec = ReadCheckpointFile(path);
  ASSERT_TRUE(sec.ok());
  ASSERT_EQ(sec->erase("slot_labels"), 1u);
  ASSERT_TRUE(WriteCheckpointFile(path + ".old", *sec).ok());
  auto old = MakeTrainer(aux);
  EXPECT_TRUE(old->Load(path + ".old").ok());
}

}  // namespace
}  // namespace e2eaff::learner
