// AR / MP arithmetic on constructed inputs, result JSON round trips, and the
// EvaluationBackend's episode counting driven with scripted reports.
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "server/episode_diagnostics.h"
#include "server/eval_metrics.h"
#include "server/evaluation_backend.h"
#include "server/step_validation.h"

namespace e2eaff::server {
namespace {

// A well-formed report with an outcome (43 state values, unit quaternions).
v1::EnvStep OutcomeStep() {
  v1::EnvStep e;
  for (int i = 0; i < 43; ++i) e.mutable_obs()->add_state(0.f);
  for (v1::Pose* p : {e.mutable_obs()->mutable_object_pose(), e.mutable_obs()->mutable_part_pose(),
                      e.mutable_obs()->mutable_hand_pose(), e.mutable_obs()->mutable_finger1_pose(),
                      e.mutable_obs()->mutable_finger2_pose()})
    p->set_qw(1.f);
  e.set_has_outcome(true);
  e.set_reward(0.5f);
  return e;
}

// The applied action of the scripted warm start and the diagnostics fields
// are checked like every other field: the message names what was wrong.
TEST(StepValidation, AppliedActionAndDiagnosticsAreChecked) {
  const StepLimits limits;
  v1::EnvStep ok = OutcomeStep();
  ASSERT_TRUE(ValidateEnvStep(ok, limits, 0).ok()) << ValidateEnvStep(ok, limits, 0);
  for (int i = 0; i < limits.action_dim; ++i) ok.add_scripted_action(i == 2 ? -1.f : 0.25f);
  EXPECT_TRUE(ValidateEnvStep(ok, limits, 0).ok()) << ValidateEnvStep(ok, limits, 0);
  auto expect_bad = [&](v1::EnvStep e, const std::string& what) {
    const absl::Status st = ValidateEnvStep(e, limits, 3);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << what;
    EXPECT_NE(st.message().find(what), std::string::npos) << st;
  };
  v1::EnvStep short_action = ok;
  short_action.mutable_scripted_action()->RemoveLast();
  expect_bad(short_action, "scripted_action has 10 values");
  v1::EnvStep big = ok;
  big.set_scripted_action(4, 1.5f);
  expect_bad(big, "scripted_action[4]");
  v1::EnvStep nan_action = ok;
  nan_action.set_scripted_action(0, std::nanf(""));
  expect_bad(nan_action, "scripted_action[0]");
  v1::EnvStep first = OutcomeStep();
  first.set_has_outcome(false);
  first.set_reward(0.f);
  first.add_scripted_action(0.f);
  expect_bad(first, "has_outcome is false");
  v1::EnvStep unlabelled = OutcomeStep();
  unlabelled.set_script_applied(true);
  expect_bad(unlabelled, "script_applied is set but scripted_action is empty");
  v1::EnvStep term = OutcomeStep();
  term.mutable_reward_terms()->set_q_term(std::nanf(""));
  expect_bad(term, "reward_terms.q_term");
  v1::EnvStep disp = OutcomeStep();
  disp.set_part_displacement(INFINITY);
  expect_bad(disp, "part_displacement");
}

ObjectEvalResult Obj(const std::string& id, int episodes, int successes) {
  ObjectEvalResult o;
  o.object_id = id;
  o.episodes = episodes;
  o.successes = successes;
  o.success_rate = SuccessRate(successes, episodes);
  return o;
}

TEST(EvalMetrics, RatesArAndMp) {
  EXPECT_DOUBLE_EQ(SuccessRate(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(SuccessRate(64, 128), 0.5);
  EXPECT_DOUBLE_EQ(SuccessRate(128, 128), 1.0);
  // Rates 1.0, 0.5 (exactly the threshold), 0.4921875, 0 -> AR = 0.498046875, MP = 2/4.
  std::vector<ObjectEvalResult> objs = {Obj("a", 128, 128), Obj("b", 128, 64), Obj("c", 128, 63), Obj("d", 128, 0)};
  EXPECT_DOUBLE_EQ(AverageSuccessRate(objs), (1.0 + 0.5 + 63.0 / 128 + 0) / 4);
  EXPECT_DOUBLE_EQ(MasterPercentage(objs), 0.5);
  EXPECT_DOUBLE_EQ(MasterPercentage(objs, 0.4), 0.75);
  EXPECT_DOUBLE_EQ(AverageSuccessRate({}), 0.0);
  EXPECT_DOUBLE_EQ(MasterPercentage({}), 0.0);
  // An object without episodes counts as 0 and stays in the denominator.
  std::vector<ObjectEvalResult> with_empty = {Obj("a", 8, 8), Obj("b", 0, 0)};
  EXPECT_DOUBLE_EQ(AverageSuccessRate(with_empty), 0.5);
  EXPECT_DOUBLE_EQ(MasterPercentage(with_empty), 0.5);
}

TEST(EvalMetrics, JsonRoundTripRecomputesAndRejects) {
  EvalResult r;
  r.task = "push_drawer";
  r.split = "test";
  r.rounds = 16;
  r.replicas = 8;
  r.objects = {Obj("a", 128, 96), Obj("b", 128, 32)};
  FinalizeEvalResult(&r);
  EXPECT_DOUBLE_EQ(r.average_success_rate, 0.5);
  EXPECT_DOUBLE_EQ(r.master_percentage, 0.5);
  nlohmann::json j = EvalResultToJson(r);
  j["AR"] = 0.99;  // never trusted from the file
  auto back = EvalResultFromJson(j);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_DOUBLE_EQ(back->average_success_rate, 0.5);
  EXPECT_EQ(back->objects[1].successes, 32);
  j["objects"][0]["successes"] = 200;
  auto bad = EvalResultFromJson(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("objects[0].successes"), std::string::npos) << bad.status();
  j.erase("split");
  EXPECT_NE(EvalResultFromJson(j).status().message().find("split"), std::string::npos);
  const std::string table = FormatEvalTable(r);
  EXPECT_NE(table.find("AR 50.0 %"), std::string::npos) << table;
  EXPECT_NE(table.find("MP 50.0 %"), std::string::npos) << table;
}

TEST(EvalMetrics, PerSubcategoryArAndMpInTableAndJson) {
  EvalResult r;
  r.task = "open_door";
  r.split = "test";
  r.objects = {Obj("l1", 8, 8), Obj("r1", 8, 0), Obj("l2", 8, 2), Obj("r2", 8, 4)};
  r.objects[0].subcategory = r.objects[2].subcategory = "one_door_left";
  r.objects[1].subcategory = r.objects[3].subcategory = "one_door_right";
  FinalizeEvalResult(&r);
  ASSERT_EQ(r.by_subcategory.size(), 2u);
  EXPECT_EQ(r.by_subcategory[0].name, "one_door_left");  // order of first appearance
  EXPECT_EQ(r.by_subcategory[0].objects, 2);
  EXPECT_DOUBLE_EQ(r.by_subcategory[0].average_success_rate, (1.0 + 0.25) / 2);
  EXPECT_DOUBLE_EQ(r.by_subcategory[0].master_percentage, 0.5);
  EXPECT_DOUBLE_EQ(r.by_subcategory[1].average_success_rate, (0.0 + 0.5) / 2);
  EXPECT_DOUBLE_EQ(r.by_subcategory[1].master_percentage, 0.5);
  EXPECT_EQ(r.by_subcategory[1].successes, 4);
  const nlohmann::json j = EvalResultToJson(r);
  ASSERT_EQ(j["by_subcategory"].size(), 2u);
  EXPECT_EQ(j["by_subcategory"][1]["subcategory"], "one_door_right");
  EXPECT_DOUBLE_EQ(j["by_subcategory"][1]["AR"].get<double>(), 0.25);
  EXPECT_EQ(j["objects"][0]["subcategory"], "one_door_left");
  // Read back: recomputed from the objects' names, not copied.
  nlohmann::json tampered = j;
  tampered["by_subcategory"] = nlohmann::json::array();
  auto back = EvalResultFromJson(tampered);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->by_subcategory.size(), 2u);
  EXPECT_DOUBLE_EQ(back->by_subcategory[0].average_success_rate, 0.625);
  const std::string table = FormatEvalTable(r);
  EXPECT_NE(table.find("one_door_left   AR  62.5 %  MP  50.0 %  (2 objects)"), std::string::npos) << table;
  EXPECT_NE(table.find("one_door_right  AR  25.0 %"), std::string::npos) << table;
  // Results without names (older servers) have no breakdown.
  EvalResult plain;
  plain.objects = {Obj("a", 2, 1)};
  FinalizeEvalResult(&plain);
  EXPECT_TRUE(plain.by_subcategory.empty());
  EXPECT_TRUE(plain.by_handle_kind.empty());
}

TEST(EvalMetrics, PerHandleKindArAndMpInTableAndJson) {
  EvalResult r;
  r.task = "pull_drawer";
  r.split = "test";
  r.objects = {Obj("h1", 8, 8), Obj("v1", 8, 0), Obj("h2", 8, 6), Obj("k1", 8, 4)};
  r.objects[0].handle_kind = r.objects[2].handle_kind = "horizontal_bar";
  r.objects[1].handle_kind = "vertical_bar";
  r.objects[3].handle_kind = "knob";
  FinalizeEvalResult(&r);
  ASSERT_EQ(r.by_handle_kind.size(), 3u);
  EXPECT_EQ(r.by_handle_kind[0].name, "horizontal_bar");
  EXPECT_DOUBLE_EQ(r.by_handle_kind[0].average_success_rate, (1.0 + 0.75) / 2);
  EXPECT_DOUBLE_EQ(r.by_handle_kind[0].master_percentage, 1.0);
  EXPECT_EQ(r.by_handle_kind[1].name, "vertical_bar");
  EXPECT_DOUBLE_EQ(r.by_handle_kind[1].master_percentage, 0.0);
  EXPECT_TRUE(r.by_subcategory.empty());
  const nlohmann::json j = EvalResultToJson(r);
  EXPECT_EQ(j["objects"][1]["handle_kind"], "vertical_bar");
  EXPECT_EQ(j["by_handle_kind"][2]["handle_kind"], "knob");
  EXPECT_DOUBLE_EQ(j["by_handle_kind"][2]["AR"].get<double>(), 0.5);
  auto back = EvalResultFromJson(j);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->by_handle_kind.size(), 3u);
  EXPECT_DOUBLE_EQ(back->by_handle_kind[0].average_success_rate, 0.875);
  nlohmann::json bad = j;
  bad["objects"][0]["handle_kind"] = 3;
  EXPECT_NE(EvalResultFromJson(bad).status().message().find("objects[0].handle_kind"), std::string::npos);
  const std::string table = FormatEvalTable(r);
  EXPECT_NE(table.find("vertical_bar  AR   0.0 %  MP   0.0 %  (1 objects)"), std::string::npos) << table;
}

// Reports of one slot for an episode of `length` steps in which near /
// grasp / displacement / success switch on at the given steps (-1 = never).
std::vector<v1::EnvStep> ScriptedEpisode(int slot, int length, int near_at, int grasp_at, int move_at,
                                         int success_at, bool success_final) {
  std::vector<v1::EnvStep> out;
  for (int t = 1; t <= length; ++t) {
    v1::EnvStep e;
    e.set_slot_id(slot);
    e.set_has_outcome(true);
    e.set_near_handle(near_at >= 0 && t == near_at);  // only at that step: "some step" must remember it
    e.set_grasped(grasp_at >= 0 && t == grasp_at);
    e.set_part_displacement(move_at >= 0 && t >= move_at ? 0.02f : 0.005f);
    e.set_success(t == length ? success_final : (success_at >= 0 && t == success_at));
    e.set_done(t == length);
    e.mutable_reward_terms()->set_dist_term(static_cast<float>(t));
    e.mutable_reward_terms()->set_offset(-1.f);
    out.push_back(e);
  }
  return out;
}

TEST(EpisodeDiagnostics, SharesTermMeansAndBreakdowns) {
  EpisodeDiagnostics d({{"door_a", "bar"}, {"door_b", "none"}});
  // Slot 0 (door_a, bar): everything, succeeded mid-episode but not at the end.
  for (const auto& e : ScriptedEpisode(0, 4, 2, 3, 3, 3, false)) d.Add(0, 0, e);
  // Slot 1 (door_b, no handle): nothing at all.
  for (const auto& e : ScriptedEpisode(1, 4, -1, -1, -1, -1, false)) d.Add(1, 1, e);
  // Slot 2 (door_a): an episode still running carries into the next iteration.
  auto running = ScriptedEpisode(2, 4, 1, -1, -1, -1, true);
  for (int t = 0; t < 2; ++t) d.Add(2, 0, running[t]);
  nlohmann::json row;
  d.WriteAndReset(&row);
  EXPECT_DOUBLE_EQ(row["episode_near_handle"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(row["episode_grasp"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(row["episode_moved"].get<double>(), 0.5);
  // Per step over all 10 reports: dist_term 1..4, 1..4, 1..2.
  EXPECT_DOUBLE_EQ(row["reward_terms_mean"]["dist_term"].get<double>(), 23.0 / 10);
  EXPECT_DOUBLE_EQ(row["reward_terms_mean"]["offset"].get<double>(), -1.0);
  EXPECT_EQ(row["reward_terms_mean"].size(), 14u);
  const auto& bar = row["diagnostics_by_handle"]["bar"];
  EXPECT_EQ(bar["episodes"], 1);
  EXPECT_DOUBLE_EQ(bar["grasp"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(bar["success_any"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(bar["success_final"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(bar["reward_terms_mean"]["dist_term"].get<double>(), 13.0 / 6);
  EXPECT_DOUBLE_EQ(row["diagnostics_by_handle"]["none"]["near_handle"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(row["diagnostics_by_object"]["door_a"]["moved"].get<double>(), 1.0);
  EXPECT_FALSE(row["diagnostics_by_object"]["door_a"].contains("reward_terms_mean"));
  EXPECT_EQ(row["diagnostics_by_object"]["door_b"]["episodes"], 1);
  // Next iteration: the running episode ends; it was near at its first step.
  for (int t = 2; t < 4; ++t) d.Add(2, 0, running[t]);
  nlohmann::json row2;
  d.WriteAndReset(&row2);
  EXPECT_DOUBLE_EQ(row2["episode_near_handle"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(row2["diagnostics_by_object"]["door_a"]["success_final"].get<double>(), 1.0);
  EXPECT_FALSE(row2["diagnostics_by_object"].contains("door_b"));
  // A reassigned slot forgets its running episode.
  d.Add(2, 0, running[0]);
  d.ResetSlot(2);
  for (int t = 1; t < 4; ++t) d.Add(2, 0, running[t]);
  nlohmann::json row3;
  d.WriteAndReset(&row3);
  EXPECT_DOUBLE_EQ(row3["episode_near_handle"].get<double>(), 0.0);
  // No episodes ended: no shares, only the (empty) breakdowns.
  nlohmann::json row4;
  d.WriteAndReset(&row4);
  EXPECT_FALSE(row4.contains("episode_grasp"));
  EXPECT_FALSE(row4.contains("reward_terms_mean"));
}

// Episodes that began from a demonstration state are counted apart and
// leave the method's episode shares alone.
TEST(EpisodeDiagnostics, DemoStartEpisodesAreCountedApart) {
  EpisodeDiagnostics d(std::vector<DiagnosticsObject>{{"door_a", "bar"}});
  for (const auto& e : ScriptedEpisode(0, 4, -1, -1, -1, -1, false)) d.Add(0, 0, e);
  for (auto e : ScriptedEpisode(1, 4, 1, 2, 2, 3, true)) {
    e.set_episode_from_demo(true);
    d.Add(1, 0, e);
  }
  nlohmann::json row;
  d.WriteAndReset(&row);
  EXPECT_DOUBLE_EQ(row["episode_grasp"].get<double>(), 0.0) << row.dump();
  EXPECT_EQ(row["diagnostics_by_object"]["door_a"]["episodes"], 1) << row.dump();
  EXPECT_EQ(row["demo_episodes"], 1) << row.dump();
  EXPECT_DOUBLE_EQ(row["demo_episode_success_final"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(row["demo_episode_success_any"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(row["demo_episode_grasp"].get<double>(), 1.0);
  nlohmann::json next;
  d.WriteAndReset(&next);
  EXPECT_FALSE(next.contains("demo_episodes"));
}

// A policy that records how often it was asked.
class CountingPolicy final : public EvalPolicy {
 public:
  int action_dim() const override { return 11; }
  absl::Status Act(const std::vector<SlotReport>& reports, std::vector<std::vector<float>>* actions) override {
    calls += static_cast<int>(reports.size());
    actions->assign(reports.size(), std::vector<float>(11, 0.f));
    return absl::OkStatus();
  }
  std::string name() const override { return "policy:counting"; }
  int calls = 0;
};

// Scripted episodes: slot s of object o succeeds at step 3 of its episodes
// when `succeeds(o, round)`; episodes are `len` steps long.
TEST(EvaluationBackend, CountsEpisodesPerObjectAndHoldsFinishedSlots) {
  CountingPolicy policy;
  const int objects = 3, replicas = 2, rounds = 4, len = 5;
  std::vector<int> slot_objects;
  for (int o = 0; o < objects; ++o)
    for (int r = 0; r < replicas; ++r) slot_objects.push_back(o);
  EvaluationBackend backend(&policy, slot_objects, {"o0", "o1", "o2"}, rounds, 7);
  // Object 0 always succeeds, object 1 on even rounds only, object 2 never.
  auto succeeds = [](int o, int round) { return o == 0 || (o == 1 && round % 2 == 0); };
  const int n = static_cast<int>(slot_objects.size());
  backend.DropSlots({0, 1, 2, 3, 4, 5});  // what the hub does at the first assignment
  EXPECT_FALSE(backend.ReadyForUpdate());
  std::vector<v1::EnvStep> steps(n);
  std::vector<int> step_in_episode(n, 0), round(n, 0);
  std::vector<bool> active(n, true);
  // First reports (no outcome).
  for (int s = 0; s < n; ++s) steps[s].set_slot_id(s);
  int guard = 0;
  while (!backend.ReadyForUpdate() && ++guard < 1000) {
    std::vector<SlotReport> reports;
    for (int s = 0; s < n; ++s) {
      if (!active[s]) continue;
      reports.push_back({s, slot_objects[s], &steps[s]});
    }
    std::vector<Decision> decisions;
    ASSERT_TRUE(backend.Process(reports, &decisions).ok());
    ASSERT_EQ(decisions.size(), reports.size());
    for (size_t k = 0; k < reports.size(); ++k) {
      const int s = reports[k].slot_id;
      if (!decisions[k].acted) {
        active[s] = false;
        EXPECT_EQ(round[s], rounds) << "slot " << s << " held early";
        continue;
      }
      ASSERT_EQ(decisions[k].action.size(), 11u);
      // The env steps: outcome of the action.
      ++step_in_episode[s];
      v1::EnvStep& e = steps[s];
      e.Clear();
      e.set_slot_id(s);
      e.set_has_outcome(true);
      // Success only at step 3 (not at the last step): "any step" counts.
      e.set_success(step_in_episode[s] == 3 && succeeds(slot_objects[s], round[s]));
      if (step_in_episode[s] == len) {
        e.set_done(true);
        e.set_timeout(true);
        step_in_episode[s] = 0;
        ++round[s];
      }
    }
  }
  ASSERT_TRUE(backend.ReadyForUpdate());
  EXPECT_FALSE(backend.complete());
  std::vector<ReleasedAction> released;
  auto m = backend.Update(&released);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(released.empty());
  EXPECT_TRUE((*m)["evaluation_complete"].get<bool>());
  EXPECT_TRUE(backend.complete());
  EXPECT_FALSE(backend.ReadyForUpdate());
  backend.DropSlots({0, 1, 2, 3, 4, 5});  // the hub rebalancing after the last Update
  EvalResult r = backend.Result();
  ASSERT_EQ(r.objects.size(), 3u);
  EXPECT_EQ(r.objects[0].episodes, rounds * replicas);
  EXPECT_EQ(r.objects[0].successes, 8);
  EXPECT_EQ(r.objects[1].successes, 4);
  EXPECT_EQ(r.objects[2].successes, 0);
  EXPECT_DOUBLE_EQ(r.objects[1].success_rate, 0.5);
  EXPECT_DOUBLE_EQ(r.average_success_rate, 0.5);
  EXPECT_DOUBLE_EQ(r.master_percentage, 2.0 / 3.0);
  // Every acted step was one policy call: n first steps + rounds * len steps per
  // slot, minus the final done step of each slot (held, no action).
  EXPECT_EQ(policy.calls, n * (rounds * len + 1) - n);
  EXPECT_EQ(r.checkpoint, "policy:counting");
}

TEST(EvaluationBackend, DroppedSlotsRestartTheirRounds) {
  CountingPolicy policy;
  EvaluationBackend backend(&policy, {0, 1}, {"a", "b"}, 1, 1);
  v1::EnvStep first0, first1, done_ok, done_fail;
  first0.set_slot_id(0);
  first1.set_slot_id(1);
  std::vector<Decision> d;
  ASSERT_TRUE(backend.Process({{0, 0, &first0}, {1, 1, &first1}}, &d).ok());
  done_ok.set_slot_id(0);
  done_ok.set_has_outcome(true);
  done_ok.set_success(true);
  done_ok.set_done(true);
  ASSERT_TRUE(backend.Process({{0, 0, &done_ok}}, &d).ok());
  EXPECT_FALSE(d[0].acted);  // slot 0 finished its one round
  // Slot 1's worker dies: the others are finished, so the hub may reassign
  // (a boundary at most once a second).
  backend.DropSlots({1});
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  ASSERT_TRUE(backend.ReadyForUpdate());
  std::vector<ReleasedAction> rel;
  auto m = backend.Update(&rel);
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE((*m)["evaluation_complete"].get<bool>());
  EXPECT_FALSE(backend.ReadyForUpdate());
  // On its new worker slot 1 starts over and fails its episode.
  ASSERT_TRUE(backend.Process({{1, 1, &first1}}, &d).ok());
  done_fail.set_slot_id(1);
  done_fail.set_has_outcome(true);
  done_fail.set_done(true);
  ASSERT_TRUE(backend.Process({{1, 1, &done_fail}}, &d).ok());
  ASSERT_TRUE(backend.ReadyForUpdate());
  ASSERT_TRUE(backend.Update(&rel).ok());
  EXPECT_TRUE(backend.complete());
  EvalResult r = backend.Result();
  EXPECT_EQ(r.objects[0].successes, 1);
  EXPECT_EQ(r.objects[1].episodes, 1);
  EXPECT_EQ(r.objects[1].successes, 0);
  // A report for a finished slot is a protocol error, not a count.
  EXPECT_EQ(backend.Process({{0, 0, &done_ok}}, &d).code(), absl::StatusCode::kFailedPrecondition);
}

// A slot that never got a worker (no capacity at the first assignment) does
// not block the evaluation: once the placed slots finished, a boundary comes.
TEST(EvaluationBackend, UnplacedSlotsGetABoundary) {
  CountingPolicy policy;
  EvaluationBackend backend(&policy, {0, 0}, {"a"}, 1, 1);
  v1::EnvStep first, done;
  first.set_slot_id(0);
  done.set_slot_id(0);
  done.set_has_outcome(true);
  done.set_done(true);
  std::vector<Decision> d;
  ASSERT_TRUE(backend.Process({{0, 0, &first}}, &d).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  EXPECT_FALSE(backend.ReadyForUpdate()) << "slot 0's episode is under way";
  ASSERT_TRUE(backend.Process({{0, 0, &done}}, &d).ok());
  ASSERT_TRUE(backend.ReadyForUpdate());
  std::vector<ReleasedAction> rel;
  auto m = backend.Update(&rel);
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE((*m)["evaluation_complete"].get<bool>());
  EXPECT_EQ((*m)["slots_waiting_for_a_worker"], 1);
  EXPECT_FALSE(backend.ReadyForUpdate()) << "rate-limited";
}

TEST(ScriptedEvalPolicy, ZeroAndUnknown) {
  auto zero = MakeScriptedEvalPolicy("zero", 11);
  ASSERT_TRUE(zero.ok());
  v1::EnvStep e;
  std::vector<std::vector<float>> a;
  ASSERT_TRUE((*zero)->Act({{0, 0, &e}}, &a).ok());
  EXPECT_EQ(a[0], std::vector<float>(11, 0.f));
  EXPECT_FALSE(MakeScriptedEvalPolicy("dance", 11).ok());
}

}  // namespace
}  // namespace e2eaff::server
