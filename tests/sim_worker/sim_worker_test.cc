// Tests of the simulator with real physics: scripted controllers on built-in
// and generated cabinets of every subcategory, pass-through, joint limits,
// rewards against hand computation, determinism, reset, stepper, configs,
// collision primitives, the robot model, the worker's env runner.
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <urdf_parser/urdf_parser.h>

#include "assets/robot_model.h"
#include "sim_worker/builtin_objects.h"
#include "sim_worker/collision.h"
#include "sim_worker/controllers.h"
#include "sim_worker/demo_starts.h"
#include "sim_worker/episode.h"
#include "sim_worker/sim_env_runner.h"
#include "sim_worker/stepper.h"
#include "server/episode_diagnostics.h"

namespace e2eaff::sim {
namespace {

using assets::Subcategory;
using Eigen::Vector3d;

const Subcategory kDoorSubs[] = {Subcategory::kOneDoorLeft, Subcategory::kOneDoorRight,
                                 Subcategory::kTwoDoorLeft, Subcategory::kTwoDoorRight};
const Subcategory kDrawerSubs[] = {Subcategory::kDrawerNoDoor, Subcategory::kDrawerWithDoor};

// A generated cabinet with bar handles (sim::MakeGeneratedBarCabinet).
std::shared_ptr<const assets::TaskObject> Generated(Subcategory sub, uint64_t seed) {
  auto obj = MakeGeneratedBarCabinet(sub, seed, ::testing::TempDir() + "/sim_gen");
  EXPECT_TRUE(obj.ok()) << obj.status();
  return obj.ok() ? *obj : nullptr;
}

EnvConfig Cfg(Task task, ControlMode mode = ControlMode::kEndEffector) {
  EnvConfig c = EnvConfig::Defaults(task);
  c.control.mode = mode;
  // E2EAFF_TEST_SUBSTEPS=K runs every physics test at K substeps per control
  // step instead of the default, to measure the step-size margin
  // (docs/PERFORMANCE_sim.md "Step size").
  if (const char* k = std::getenv("E2EAFF_TEST_SUBSTEPS")) c.physics.substeps = std::atoi(k);
  return c;
}

struct EpisodeStats {
  double max_q = -1e9, min_q = 1e9, final_q = 0, max_pen = 0;
  bool success_any = false;
  int contact_steps = 0;
};

EpisodeStats RunScript(std::shared_ptr<const assets::TaskObject> obj, Task task, Script script,
                       int length = 192, uint64_t seed = 1) {
  EnvConfig cfg = Cfg(task);
  cfg.task.episode_length = length;
  auto env = Env::Create(obj, cfg, seed);
  EXPECT_TRUE(env.ok()) << env.status();
  EpisodeStats s;
  if (!env.ok()) return s;
  auto ctl = MakeScriptedController(script);
  StepResult r;
  for (int t = 0; t < length; ++t) {
    auto a = ctl->Act(**env);
    absl::Status st = (*env)->Step(a, &r);
    EXPECT_TRUE(st.ok()) << st;
    if (!st.ok()) break;
    s.max_q = std::max(s.max_q, r.obs.q);
    s.min_q = std::min(s.min_q, r.obs.q);
    s.max_pen = std::max(s.max_pen, r.max_penetration_m);
    s.success_any |= r.success;
    s.contact_steps += r.contacts.empty() ? 0 : 1;
    for (const auto& c : r.contacts) EXPECT_TRUE(c.point_in_part.allFinite());
  }
  s.final_q = r.obs.q;
  return s;
}

// ---------------------------------------------------------------- robot

TEST(RobotModel, UrdfParsesWithLimitsAndClouds) {
  const assets::RobotModel m = assets::MakePandaModel();
  auto model = urdf::parseURDF(assets::PandaUrdf(m));
  ASSERT_TRUE(model);
  for (const auto& name : m.actuated_joints) {
    auto j = model->getJoint(name);
    ASSERT_TRUE(j) << name;
    ASSERT_TRUE(j->limits) << name;
  }
  EXPECT_NEAR(model->getJoint("panda_joint4")->limits->upper, -0.0698, 1e-9);
  EXPECT_NEAR(model->getJoint("panda_finger_joint1")->limits->effort, 20, 1e-9);
  EXPECT_NEAR(model->getLink("panda_link1")->inertial->mass, 4.97, 1e-9);
  const auto pose = m.DefaultPose();
  EXPECT_NEAR(pose[5], 0.3 * (-3.0718 - 0.0698), 1e-9);  // joint 4 ≈ −0.94
  EXPECT_NEAR(pose[7], 0.3 * (-0.0175 + 3.7525), 1e-9);  // joint 6 ≈ 1.12
  EXPECT_NEAR(pose[9], 0.04, 1e-12);
  for (int f = 0; f < 2; ++f) {
    ASSERT_EQ(m.finger_cloud[f].size(), 32u);
    for (const auto& p : m.finger_cloud[f]) {  // on the finger box surface
      const double ylo = f == 0 ? 0.0 : -0.02;
      const bool on = std::abs(std::abs(p.x()) - 0.01) < 1e-9 || std::abs(p.y() - ylo) < 1e-9 ||
                      std::abs(p.y() - ylo - 0.02) < 1e-9 || std::abs(p.z()) < 1e-9 ||
                      std::abs(p.z() - 0.05) < 1e-9;
      EXPECT_TRUE(on) << p.transpose();
    }
  }
  EXPECT_EQ(m.FindJoint("panda_joint3")->armature, 0.1);
  EXPECT_EQ(m.FindJoint("panda_finger_joint2")->armature, 0.2);
}

// ---------------------------------------------------------------- collision

TEST(Collision, CapsuleBoxDepthNormalAndMiss) {
  Obb box;
  box.half = Vector3d(0.1, 0.2, 0.3);
  Contact c;
  // Horizontal capsule 5 mm into the +x face.
  ASSERT_TRUE(CapsuleBox(Vector3d(0.11, -0.05, 0), Vector3d(0.11, 0.05, 0), 0.015, box, &c));
  EXPECT_NEAR(c.depth, 0.005, 1e-6);
  EXPECT_NEAR(c.normal.x(), 1.0, 1e-9);
  // Tilted capsule: only its lower end touches (depth from the end point).
  ASSERT_TRUE(CapsuleBox(Vector3d(0.105, 0, 0.0), Vector3d(0.3, 0, 0.1), 0.01, box, &c));
  EXPECT_NEAR(c.depth, 0.005, 1e-5);
  EXPECT_FALSE(CapsuleBox(Vector3d(0.2, 0, 0), Vector3d(0.3, 0, 0), 0.05, box, &c));
  // Centre inside the box: pushed out through the nearest face (+z).
  ASSERT_TRUE(CapsuleBox(Vector3d(0, 0, 0.29), Vector3d(0, 0, 0.29), 0.01, box, &c));
  EXPECT_NEAR(c.normal.z(), 1.0, 1e-9);
  EXPECT_NEAR(c.depth, 0.02, 1e-9);
}

TEST(Collision, TriangleSoupWithThickness) {
  // A single-sided 1 m² square at z = 0, as an open soup.
  std::vector<Vector3d> v = {{-0.5, -0.5, 0}, {0.5, -0.5, 0}, {0.5, 0.5, 0}, {-0.5, 0.5, 0}};
  std::vector<Eigen::Vector3i> t = {{0, 1, 2}, {0, 2, 3}};
  TriangleBvh bvh;
  bvh.Build(v, t);
  Contact c;
  ASSERT_TRUE(bvh.CapsuleQuery(Vector3d(0.1, 0.1, 0.012), Vector3d(0.1, 0.1, 0.012), 0.01, 0.01, &c));
  EXPECT_NEAR(c.depth, 0.003, 1e-9);
  EXPECT_NEAR(c.normal.z(), 1.0, 1e-9);
  ASSERT_TRUE(bvh.CapsuleQuery(Vector3d(0.1, 0.1, -0.012), Vector3d(0.1, 0.1, -0.012), 0.01, 0.01, &c));
  EXPECT_NEAR(c.normal.z(), -1.0, 1e-9);  // double-sided
  EXPECT_FALSE(bvh.CapsuleQuery(Vector3d(0.1, 0.1, 0.05), Vector3d(0.2, 0.1, 0.05), 0.01, 0.01, &c));
  EXPECT_FALSE(bvh.CapsuleQuery(Vector3d(0.7, 0.1, 0.0), Vector3d(0.8, 0.1, 0.0), 0.01, 0.01, &c));
}

// ---------------------------------------------------------------- config

TEST(Config, ShippedTaskConfigsEqualTheDefaults) {
  // configs/sim/env_<task>.json document the defaults (`e2eaff-sim config
  // --task T`); they must not drift from the code.
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  if (src == nullptr) GTEST_SKIP() << "E2EAFF_SOURCE_DIR not set (run through ctest)";
  for (Task task : {Task::kCloseDoor, Task::kOpenDoor, Task::kPushDrawer, Task::kPullDrawer}) {
    const std::string path = std::string(src) + "/configs/sim/env_" + TaskName(task) + ".json";
    std::ifstream in(path);
    ASSERT_TRUE(in) << path;
    const nlohmann::json shipped = nlohmann::json::parse(in, nullptr, false);
    ASSERT_FALSE(shipped.is_discarded()) << path;
    EXPECT_EQ(shipped, EnvConfig::Defaults(task).ToJson())
        << path << " differs from the defaults; regenerate with e2eaff-sim config --task " << TaskName(task);
  }
}

TEST(Config, FromJsonDefaultsOverridesAndErrors) {
  auto c = EnvConfig::FromJson(nlohmann::json::parse(
      R"({"task": {"task": "pull_drawer", "episode_length": 100},
          "control": {"mode": "end_effector"}, "physics": {"substeps": 20}})"));
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->task.task, Task::kPullDrawer);
  EXPECT_EQ(c->task.episode_length, 100);
  EXPECT_EQ(c->task.q_weight, 20.0);
  EXPECT_EQ(c->task.reward_offset, -0.75);
  EXPECT_EQ(c->task.dist_threshold, 0.12);
  EXPECT_EQ(c->control.mode, ControlMode::kEndEffector);
  EXPECT_EQ(c->control.pd_stiffness, 400.0);
  EXPECT_EQ(c->physics.substeps, 20);
  // Round trip.
  auto back = EnvConfig::FromJson(c->ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->ToJson(), c->ToJson());
  auto bad = EnvConfig::FromJson(nlohmann::json::parse(R"({"task": {"task": "close_door"}, "physics": {"substep": 3}})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("env.physics.substep"), std::string::npos) << bad.status();
  auto range = EnvConfig::FromJson(nlohmann::json::parse(R"({"task": {"task": "close_door", "start_q": -1}})"));
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.status().message().find("env.task.start_q"), std::string::npos) << range.status();
  EXPECT_FALSE(EnvConfig::FromJson(nlohmann::json::parse(R"({"task": {"task": "fly"}})")).ok());
  EXPECT_FALSE(EnvConfig::FromJson(nlohmann::json::parse(R"({"control": {}})")).ok());
}

// ---------------------------------------------------------------- rewards

TEST(Reward, HandComputedTerms) {
  TaskConfig cd = TaskConfig::Defaults(Task::kCloseDoor);
  RewardInputs in;
  in.hand_tip = Vector3d(0.05, 0, 0);
  in.handle = Vector3d(0, 0, 0);
  in.q = 0.2;
  in.open_dir = -1;
  in.hand_rotation = Eigen::AngleAxisd(0.3, Vector3d::UnitZ()).toRotationMatrix();
  in.part_rotation = Eigen::Matrix3d::Identity();
  RewardTerms t = ComputeReward(cd, in);
  const double dist = 2 * std::pow(1 / (1 + 0.05 * 0.05), 2);  // d ≤ 0.1: doubled
  const double a = std::cos(0.3), b = -std::cos(0.3) * -1;   // y·y, −x·x·open_dir
  EXPECT_NEAR(t.d, 0.05, 1e-12);
  EXPECT_NEAR(t.dist_term, dist, 1e-12);
  EXPECT_NEAR(t.rot, 0.5 * (a * a + b * b), 1e-12);
  EXPECT_NEAR(t.q_term, -2.0, 1e-12);
  EXPECT_NEAR(t.total, dist + 0.5 * 0.5 * (a * a + b * b) - 2.0, 1e-12);
  in.has_handle = false;
  EXPECT_NEAR(ComputeReward(cd, in).dist_term, 0.0, 1e-12);

  TaskConfig od = TaskConfig::Defaults(Task::kOpenDoor);
  in.has_handle = true;
  in.hand_tip = Vector3d(0.2, 0, 0);
  in.finger_action[0] = -1;
  in.finger_action[1] = -0.5;
  in.max_point = Vector3d(0.2, 0.05, 0);
  t = ComputeReward(od, in);
  const double dist_o = std::pow(1 / (1 + 0.04), 2);  // d = 0.2 > 0.12: not doubled
  const double ao = std::sin(0.3) * 1.0;  // y_hand·x_part = sin
  const double bo = -std::sin(0.3);       // x_hand·y_part = −sin
  EXPECT_NEAR(t.dist_term, dist_o, 1e-12);
  EXPECT_NEAR(t.rot, 0.5 * (ao * ao - bo * bo), 1e-12);
  EXPECT_NEAR(t.grip_term, 0.1 * 1.5, 1e-12);
  EXPECT_NEAR(t.q_term, 2.0, 1e-12);
  EXPECT_NEAR(t.offset, -0.75, 1e-12);
  EXPECT_NEAR(t.mpr_term, 0.01 * 2 * std::pow(1 / (1 + 0.0025), 2), 1e-12);
  EXPECT_NEAR(t.total, t.dist_term + 0.5 * t.rot + 2.0 + 0.15 - 0.75 + t.mpr_term, 1e-12);

  TaskConfig pd = TaskConfig::Defaults(Task::kPullDrawer);
  in.max_point.reset();
  t = ComputeReward(pd, in);
  EXPECT_NEAR(t.q_term, 4.0, 1e-12);
  EXPECT_NEAR(t.grip_term, 0.0, 1e-12);
  EXPECT_NEAR(t.mpr_term, 0.0, 1e-12);

  // shaping "grasp_gated": opening pays double while grasped, plus the bonus;
  // the grip term flips sign while the tip is beyond the threshold (d = 0.2).
  TaskConfig gg = od;
  gg.shaping = "grasp_gated";
  in.max_point.reset();
  const RewardTerms paper = ComputeReward(od, in);
  RewardTerms far = ComputeReward(gg, in);
  EXPECT_NEAR(far.q_term, paper.q_term, 1e-12);
  EXPECT_NEAR(far.grip_term, -paper.grip_term, 1e-12);
  EXPECT_NEAR(far.offset, paper.offset, 1e-12);
  in.grasped = true;
  in.hand_tip = Vector3d(0.05, 0, 0);
  const RewardTerms held = ComputeReward(gg, in);
  EXPECT_NEAR(held.q_term, 2 * 2.0, 1e-12);
  EXPECT_NEAR(held.grip_term, 0.1 * 1.5, 1e-12);
  EXPECT_NEAR(held.offset, -0.75 + gg.grasp_bonus, 1e-12);
  EXPECT_NEAR(held.total, held.dist_term + held.rot_term + held.q_term + held.grip_term + held.offset, 1e-12);
  // shaping "held": the same while grasped; no q term without the grasp.
  TaskConfig hs = od;
  hs.shaping = "held";
  EXPECT_NEAR(ComputeReward(hs, in).total, held.total, 1e-12);
  in.grasped = false;
  const RewardTerms loose = ComputeReward(hs, in);
  EXPECT_NEAR(loose.q_term, 0.0, 1e-12);
  EXPECT_NEAR(loose.offset, -0.75, 1e-12);
  EXPECT_NEAR(ComputeReward(gg, in).q_term, paper.q_term, 1e-12);  // grasp_gated still pays it
  in.grasped = true;
  TaskConfig cg = cd;
  cg.shaping = "grasp_gated";  // the close tasks keep the method's terms
  EXPECT_NEAR(ComputeReward(cg, in).total, ComputeReward(cd, in).total, 1e-12);
  in.grasped = false;

  EXPECT_TRUE(SuccessAt(cd, 0.009));
  EXPECT_FALSE(SuccessAt(cd, 0.011));
  EXPECT_TRUE(SuccessAt(pd, 0.091));
  EXPECT_FALSE(SuccessAt(pd, 0.089));
}

TEST(Reward, EnvMatchesHandComputationInConstructedState) {
  for (Task task : {Task::kCloseDoor, Task::kPullDrawer}) {
    auto obj = MakeBuiltinCabinet(IsDoorTask(task) ? Subcategory::kOneDoorRight : Subcategory::kDrawerWithDoor);
    EnvConfig cfg = Cfg(task, ControlMode::kJoint);
    auto env = std::move(*Env::Create(obj, cfg, 3));
    ASSERT_TRUE(env->SetTargetJoint(0.005, 0).ok());
    std::vector<double> zero(kJointActionDim, 0.0);
    StepResult r;
    ASSERT_TRUE(env->Step(zero, &r).ok());
    // Hand computation from the observed poses and the object's data.
    const Eigen::Isometry3d part = r.obs.part.ToIsometry();
    const Vector3d handle = part * obj->handle_in_part;
    const double d = (r.obs.hand_tip.position - handle).norm();
    const TaskConfig& tc = cfg.task;
    const double dist = std::pow(1 / (1 + d * d), 2) * (d <= tc.dist_threshold ? 2 : 1);
    const Eigen::Matrix3d H = r.obs.hand.rotation.toRotationMatrix(), P = part.linear();
    double a, b;
    if (task == Task::kCloseDoor) {
      a = H.col(1).dot(P.col(1));
      b = -H.col(0).dot(P.col(0)) * obj->open_dir;
    } else {
      a = H.col(1).dot(P.col(1));
      b = -H.col(0).dot(P.col(0));
    }
    const double rot = 0.5 * ((a > 0 ? a * a : -a * a) + (b > 0 ? b * b : -b * b));
    const double expect = dist + 0.5 * rot + tc.q_weight * r.obs.q + tc.reward_offset;
    EXPECT_NEAR(r.reward, expect, 1e-9) << TaskName(task);
    EXPECT_EQ(r.success, SuccessAt(tc, r.obs.q));
    // Hand tip = hand origin + 0.13 z_hand.
    EXPECT_NEAR((r.obs.hand_tip.position - (r.obs.hand.position + 0.13 * H.col(2))).norm(), 0, 1e-9);
    // State layout: dims 18/19 = q, qdot; 23–26 hand quaternion; 43–48 zero.
    EXPECT_FLOAT_EQ(r.obs.state[18], static_cast<float>(r.obs.q));
    EXPECT_FLOAT_EQ(r.obs.state[23], static_cast<float>(r.obs.hand.rotation.w()));
    for (int i = 43; i < kStateDim; ++i) EXPECT_EQ(r.obs.state[i], 0.0f);
    for (float v : r.obs.state) EXPECT_LE(std::abs(v), 5.0f);
  }
}

// ---------------------------------------------------------------- scripted tasks

TEST(Scripted, PushClosesEveryDoorSubcategory) {
  for (Subcategory sub : kDoorSubs) {
    EpisodeStats s = RunScript(MakeBuiltinCabinet(sub), Task::kCloseDoor, Script::kPush);
    EXPECT_TRUE(s.success_any) << "builtin " << static_cast<int>(sub) << " final q " << s.final_q;
    EXPECT_LT(s.max_pen, 0.01);
    EXPECT_GT(s.contact_steps, 10);
    auto gen = Generated(sub, 5);
    ASSERT_TRUE(gen);
    s = RunScript(gen, Task::kCloseDoor, Script::kPush);
    EXPECT_TRUE(s.success_any) << "generated " << gen->id << " final q " << s.final_q;
    EXPECT_LT(s.max_pen, 0.01);
  }
}

TEST(Scripted, PushClosesEveryDrawerSubcategory) {
  for (Subcategory sub : kDrawerSubs) {
    EpisodeStats s = RunScript(MakeBuiltinCabinet(sub), Task::kPushDrawer, Script::kPush);
    EXPECT_TRUE(s.success_any) << "builtin " << static_cast<int>(sub) << " final q " << s.final_q;
    auto gen = Generated(sub, 5);
    ASSERT_TRUE(gen);
    s = RunScript(gen, Task::kPushDrawer, Script::kPush);
    EXPECT_TRUE(s.success_any) << "generated " << gen->id << " final q " << s.final_q;
    EXPECT_LT(s.max_pen, 0.01);
  }
}

TEST(Scripted, PushClosesDrawerWithTriangleMeshCollision) {
  // The same cabinet collided as triangle soups (PartNet path) instead of boxes.
  auto obj = Generated(Subcategory::kDrawerNoDoor, 5);
  ASSERT_TRUE(obj);
  EnvConfig cfg = Cfg(Task::kPushDrawer);
  cfg.physics.collision_source = "meshes";
  auto env = std::move(*Env::Create(obj, cfg, 1));
  auto env2 = std::move(*Env::Create(obj, cfg, 2));  // shares the triangle trees
  auto ctl = MakeScriptedController(Script::kPush);
  StepResult r;
  bool success = false;
  double max_pen = 0;
  int contact_steps = 0;
  for (int t = 0; t < 192; ++t) {
    auto a = ctl->Act(*env);
    ASSERT_TRUE(env->Step(a, &r).ok());
    success |= r.success;
    max_pen = std::max(max_pen, r.max_penetration_m);
    contact_steps += r.contacts.empty() ? 0 : 1;
  }
  EXPECT_TRUE(success) << "final q " << r.obs.q;
  EXPECT_GT(contact_steps, 10);
  EXPECT_LT(max_pen, 0.01);
}

// Generator seeds for the scripted open tasks: the first three, not a
// selection. Over seeds 1..8 (`build/bench/sim/script_sweep`,
// docs/PERFORMANCE_sim.md "Known limitations") hook and grasp open 8/8
// drawer-without-door and 8/8 drawer-with-door cabinets.
constexpr uint64_t kOpenSeeds[] = {1, 2, 3};

TEST(Scripted, HookAndPullOpensDrawerWithBarHandle) {
  for (Subcategory sub : kDrawerSubs) {
    EpisodeStats s = RunScript(MakeBuiltinCabinet(sub), Task::kPullDrawer, Script::kHookPull);
    EXPECT_GT(s.max_q, 0.09) << "builtin " << static_cast<int>(sub);
    for (uint64_t seed : kOpenSeeds) {
      auto gen = Generated(sub, seed);
      ASSERT_TRUE(gen);
      s = RunScript(gen, Task::kPullDrawer, Script::kHookPull);
      EXPECT_GT(s.max_q, 0.09) << "generated " << gen->id << " seed " << seed;
      EXPECT_LT(s.max_pen, 0.01);
    }
  }
}

TEST(Scripted, GraspHoldsHandleWhilePulling) {
  for (Subcategory sub : kDrawerSubs) {
    for (uint64_t g = 0; g <= std::size(kOpenSeeds); ++g) {
      auto obj = g == 0 ? std::shared_ptr<const assets::TaskObject>(MakeBuiltinCabinet(sub))
                        : Generated(sub, kOpenSeeds[g - 1]);
      ASSERT_TRUE(obj);
      EnvConfig cfg = Cfg(Task::kPullDrawer);
      auto env = std::move(*Env::Create(obj, cfg, 1));
      auto ctl = MakeScriptedController(Script::kGraspPull);
      StepResult r;
      double q_at_grasp = -1, max_slip = 0, max_slip_to_success = 0, max_q = 0;
      Eigen::Vector3d offset0 = Eigen::Vector3d::Zero();
      for (int t = 0; t < 192; ++t) {
        auto a = ctl->Act(*env);
        ASSERT_TRUE(env->Step(a, &r).ok());
        const Vector3d mid = 0.5 * (r.obs.finger1.position + r.obs.finger2.position);
        const Vector3d rel = r.obs.part.ToIsometry().inverse() * mid;  // fingers in the part frame
        // Closed on the handle: fingers shut onto something, a finger touching the part.
        bool finger_touch = false;
        for (const auto& c : r.contacts) finger_touch |= c.part != GripperPart::kHand;
        // The reference is taken once the controller starts pulling (phase
        // 3, after its closing phase), so the closing motion itself is not
        // counted as slip.
        const bool closed = ctl->phase() == 3 && r.obs.robot_q[9] + r.obs.robot_q[10] < 0.06 &&
                            r.obs.robot_q[9] + r.obs.robot_q[10] > 0.004 && finger_touch;
        if (q_at_grasp < 0 && closed) {
          q_at_grasp = r.obs.q;
          offset0 = rel;
        }
        if (q_at_grasp >= 0 && r.obs.q > q_at_grasp + 0.01) {
          const double slip = (rel - offset0).norm();
          max_slip = std::max(max_slip, slip);
          if (max_q < q_at_grasp + 0.09) max_slip_to_success = std::max(max_slip_to_success, slip);
        }
        max_q = std::max(max_q, r.obs.q);
      }
      ASSERT_GE(q_at_grasp, 0) << "never grasped: " << obj->id;
      EXPECT_GT(max_q, q_at_grasp + 0.09) << obj->id;
      // Fingers stay on the handle while it moves: ≤ 2.5 cm creep (friction
      // smoothing, docs/PERFORMANCE_sim.md) while the drawer opens the 9 cm of
      // the success criterion, ≤ 3.5 cm over the whole pull (≈ 0.18 m).
      EXPECT_LT(max_slip_to_success, 0.025) << obj->id;
      EXPECT_LT(max_slip, 0.035) << obj->id;
    }
  }
}

TEST(Scripted, GraspOpensEveryDoorSubcategoryAlongTheArc) {
  // The grasp-and-pull on doors: a yawed grasp across the vertical bar, the
  // pull goal on the hinge arc. Measured over seeds 1..8 (script_sweep
  // --only grasp_pull): 8/8, 8/8, 6/8, 8/8; the narrow two-door-left doors
  // open only just past the 0.09 rad criterion (0.082–0.34 rad), so that
  // subcategory may miss one of the three seeds here; the others must not.
  for (Subcategory sub : kDoorSubs) {
    EpisodeStats s = RunScript(MakeBuiltinCabinet(sub), Task::kOpenDoor, Script::kGraspPull);
    EXPECT_TRUE(s.success_any) << "builtin " << static_cast<int>(sub) << " max q " << s.max_q;
    int opened = 0;
    std::string missed;
    for (uint64_t seed : kOpenSeeds) {
      auto gen = Generated(sub, seed);
      ASSERT_TRUE(gen);
      s = RunScript(gen, Task::kOpenDoor, Script::kGraspPull);
      opened += s.success_any ? 1 : 0;
      if (!s.success_any) missed += " " + gen->id + " (max q " + std::to_string(s.max_q) + ")";
      EXPECT_LT(s.max_pen, 0.01);
      EXPECT_LE(s.max_q, gen->q_open_limit + 0.01);
    }
    const int need = sub == Subcategory::kTwoDoorLeft ? static_cast<int>(std::size(kOpenSeeds)) - 1
                                                      : static_cast<int>(std::size(kOpenSeeds));
    EXPECT_GE(opened, need) << "not opened:" << missed;
  }
}

// The episode diagnostics as the server computes them from the worker's
// reports (FillStepDiagnostics -> EpisodeDiagnostics), on real episodes: the
// scripted grasp-and-pull reaches, grasps, moves and opens the door; the zero
// controller does none of it.
nlohmann::json DiagnosticsOfEpisode(Controller& ctl, std::shared_ptr<const assets::TaskObject> obj) {
  EnvConfig cfg = Cfg(Task::kOpenDoor);
  auto env = Env::Create(obj, cfg, 1);
  EXPECT_TRUE(env.ok()) << env.status();
  server::EpisodeDiagnostics d({{obj->id, assets::HandleKindOf(*obj)}});
  StepResult r;
  ctl.Reset();
  for (int t = 0; t < cfg.task.episode_length; ++t) {
    auto a = ctl.Act(**env);
    EXPECT_TRUE((*env)->Step(a, &r).ok());
    v1::EnvStep e;
    e.set_slot_id(0);
    e.set_has_outcome(true);
    e.set_success(r.success);
    e.set_done(r.done);
    FillStepDiagnostics(r, &e);
    EXPECT_NEAR(e.reward_terms().total(), r.reward, 1e-5);
    d.Add(0, 0, e);
  }
  nlohmann::json row;
  d.WriteAndReset(&row);
  return row;
}

class ZeroController final : public Controller {
 public:
  std::vector<double> Act(const Env& env) override { return std::vector<double>(env.action_dim(), 0.0); }
};

TEST(Diagnostics, ScriptedOpenDoorReachesGraspsMovesAndOpensZeroDoesNot) {
  auto obj = std::shared_ptr<const assets::TaskObject>(MakeBuiltinCabinet(Subcategory::kOneDoorLeft));
  auto script = MakeScriptedController(Script::kGraspPull);
  const nlohmann::json s = DiagnosticsOfEpisode(*script, obj);
  EXPECT_EQ(s["diagnostics_by_object"][obj->id]["episodes"], 1) << s.dump();
  EXPECT_EQ(s.value("episode_near_handle", -1.0), 1.0) << s.dump();
  EXPECT_EQ(s.value("episode_grasp", -1.0), 1.0) << s.dump();
  EXPECT_EQ(s.value("episode_moved", -1.0), 1.0) << s.dump();
  EXPECT_EQ(s["diagnostics_by_object"][obj->id].value("success_any", -1.0), 1.0) << s.dump();
  EXPECT_GT(s["reward_terms_mean"].value("q_term", 0.0), 0.0) << s.dump();
  ZeroController zero;
  const nlohmann::json z = DiagnosticsOfEpisode(zero, obj);
  EXPECT_EQ(z.value("episode_near_handle", -1.0), 0.0) << z.dump();
  EXPECT_EQ(z.value("episode_grasp", -1.0), 0.0) << z.dump();
  EXPECT_EQ(z.value("episode_moved", -1.0), 0.0) << z.dump();
  EXPECT_EQ(z["diagnostics_by_object"][obj->id].value("success_any", -1.0), 0.0) << z.dump();
  EXPECT_EQ(z["diagnostics_by_object"][obj->id].value("success_final", -1.0), 0.0) << z.dump();
  // The hand never came within the threshold: the mean distance says how far.
  EXPECT_GT(z["reward_terms_mean"].value("d", 0.0), EnvConfig::Defaults(Task::kOpenDoor).task.dist_threshold);
}

// ---------------------------------------------------------------- physics limits

TEST(Physics, FingerAtMaxSpeedDoesNotPassThroughPanels) {
  // Built-in and generated cabinets of every subcategory, collided as boxes
  // and as triangle soups.
  std::vector<std::shared_ptr<const assets::TaskObject>> objects;
  for (Subcategory sub : kDoorSubs) objects.push_back(Generated(sub, 1));
  for (Subcategory sub : kDrawerSubs) objects.push_back(Generated(sub, 1));
  objects.push_back(MakeBuiltinCabinet(Subcategory::kOneDoorLeft));
  objects.push_back(MakeBuiltinCabinet(Subcategory::kDrawerNoDoor));
  for (const auto& obj : objects) {
    ASSERT_TRUE(obj);
    for (const char* source : {"auto", "meshes"}) {
      const Task task = obj->joint_kind == assets::JointKind::kRevolute ? Task::kOpenDoor : Task::kPullDrawer;
      EnvConfig cfg = Cfg(task);
      cfg.physics.collision_source = source;
      cfg.control.ee_max_linear_mps = 3.0;  // faster than any controller here needs
      auto env = std::move(*Env::Create(obj, cfg, 2));
      // Aim 0.2 m behind the panel face, 5 cm below and beside the handle
      // (doors: toward the hinge, so the point stays on the panel).
      const Eigen::Isometry3d part = env->observation().part.ToIsometry();
      const Vector3d face_n = PartFrontNormal(*env);
      const Vector3d handle = part * obj->handle_in_part;
      Vector3d side(0, 0.12, 0);
      if (IsDoorTask(task)) {
        Vector3d to_hinge = part.translation() - handle;
        to_hinge.z() = 0;
        to_hinge -= to_hinge.dot(face_n) * face_n;
        side = 0.08 * to_hinge.normalized();
      }
      const Vector3d goal = handle + Vector3d(0, 0, -0.05) + side - 0.2 * face_n;
      auto ram = MakeRamController(goal, -1.0);
      StepResult r;
      double max_pen = 0, min_front = 1e9;
      // The panel's front plane: the part frame's outer face, world x of the
      // closed panel minus its thickness.
      const double panel_back_x = handle.x() - 0.07;
      for (int t = 0; t < 120; ++t) {
        auto a = ram->Act(*env);
        ASSERT_TRUE(env->Step(a, &r).ok());
        max_pen = std::max(max_pen, r.max_penetration_m);
        for (const Pose& p : {r.obs.finger1, r.obs.finger2, r.obs.hand_tip})
          min_front = std::min(min_front, p.position.x());
      }
      EXPECT_GT(min_front, panel_back_x - 0.02) << source << " " << obj->id;
      EXPECT_GT(max_pen, 0.0) << source << " " << obj->id << ": the ram never touched the panel";
      EXPECT_LT(max_pen, 0.01) << source << " " << obj->id;
      EXPECT_LT(r.obs.q, 0.01) << source << " " << obj->id;  // pushed shut, not through
      EXPECT_GT(r.obs.q, -0.01) << source << " " << obj->id;
    }
  }
}

TEST(Physics, FullScaleRandomActionsStayStableInBothModes) {
  for (ControlMode mode : {ControlMode::kJoint, ControlMode::kEndEffector}) {
    auto obj = MakeBuiltinCabinet(Subcategory::kTwoDoorLeft);
    auto env = std::move(*Env::Create(obj, Cfg(Task::kCloseDoor, mode), 12));
    auto ctl = MakeRandomController(21);
    StepResult r;
    double max_pen = 0;
    for (int t = 0; t < 192; ++t) {
      auto a = ctl->Act(*env);
      ASSERT_TRUE(env->Step(a, &r).ok()) << "step " << t;
      max_pen = std::max(max_pen, r.max_penetration_m);
      for (float v : r.obs.state) ASSERT_TRUE(std::isfinite(v));
    }
    EXPECT_LT(max_pen, 0.02);
    EXPECT_GE(r.obs.q, -0.01);
    EXPECT_LE(r.obs.q, obj->q_open_limit + 0.01);
  }
}

TEST(Physics, JointLimitsHold) {
  auto obj = MakeBuiltinCabinet(Subcategory::kDrawerNoDoor);
  EnvConfig cfg = Cfg(Task::kPushDrawer, ControlMode::kJoint);
  cfg.physics.arm_links_collide = false;  // free motion to the limits
  cfg.task.episode_length = 1000;
  auto env = std::move(*Env::Create(obj, cfg, 4));
  const assets::RobotModel& m = env->robot();
  StepResult r;
  for (int phase = 0; phase < 2; ++phase) {
    std::vector<double> a(kJointActionDim, phase == 0 ? 1.0 : -1.0);
    for (int t = 0; t < 90; ++t) {
      ASSERT_TRUE(env->Step(a, &r).ok());
      for (int i = 0; i < 11; ++i) {
        const assets::RobotJoint* j = m.FindJoint(m.actuated_joints[i]);
        EXPECT_GE(r.obs.robot_q[i], j->lower - 0.02) << j->name;
        EXPECT_LE(r.obs.robot_q[i], j->upper + 0.02) << j->name;
      }
    }
    // The limits are reached (stops act, not only the target clamp).
    const assets::RobotJoint* j4 = m.FindJoint("panda_joint4");
    EXPECT_NEAR(r.obs.robot_q[5], phase == 0 ? j4->upper : j4->lower, 0.05);
    EXPECT_NEAR(r.obs.robot_q[9], phase == 0 ? 0.04 : 0.0, 0.003);
  }
  // Target joint stops: q stays in [0, q_open_limit] while pushed closed.
  EXPECT_GT(r.obs.q, -0.01);
}

// ---------------------------------------------------------------- determinism & reset

std::vector<std::vector<double>> RandomRollout(Env& env, uint64_t seed, int steps) {
  auto ctl = MakeRandomController(seed);
  std::vector<std::vector<double>> states;
  StepResult r;
  for (int t = 0; t < steps; ++t) {
    auto a = ctl->Act(env);
    EXPECT_TRUE(env.Step(a, &r).ok());
    states.push_back(env.FullState());
    states.back().push_back(r.reward);
    for (float v : r.obs.state) states.back().push_back(v);
  }
  return states;
}

TEST(Determinism, SameSeedSameTrajectoryBitForBit) {
  auto obj = MakeBuiltinCabinet(Subcategory::kTwoDoorLeft);
  EnvConfig cfg = Cfg(Task::kCloseDoor, ControlMode::kJoint);
  auto e1 = std::move(*Env::Create(obj, cfg, 42));
  auto e2 = std::move(*Env::Create(obj, cfg, 42));
  auto s1 = RandomRollout(*e1, 9, 192);
  auto s2 = RandomRollout(*e2, 9, 192);
  ASSERT_EQ(s1.size(), s2.size());
  for (size_t t = 0; t < s1.size(); ++t) ASSERT_EQ(s1[t], s2[t]) << "step " << t;
  // A different seed gives a different start (pose noise).
  auto e3 = std::move(*Env::Create(obj, cfg, 43));
  EXPECT_NE(e3->FullState(), Env::Create(obj, cfg, 42).value()->FullState());
}

TEST(Reset, RestoresEveryStateVariable) {
  auto obj = MakeBuiltinCabinet(Subcategory::kDrawerWithDoor);
  EnvConfig cfg = Cfg(Task::kPushDrawer, ControlMode::kJoint);
  auto env = std::move(*Env::Create(obj, cfg, 5));
  env->Reset(77);
  const std::vector<double> start = env->FullState();
  const std::array<double, 9> targets0 = env->pd_targets();
  RandomRollout(*env, 1, 60);
  EXPECT_NE(env->FullState(), start);
  env->Reset(77);
  EXPECT_EQ(env->FullState(), start);
  EXPECT_EQ(env->pd_targets(), targets0);  // PD targets reset too (method.md §12)
  EXPECT_EQ(env->observation().q, cfg.task.start_q);
  // Noise is small and seeded; targets equal the noisy start pose.
  const auto pose = env->robot().DefaultPose();
  for (int i = 0; i < 9; ++i) {
    EXPECT_LE(std::abs(env->observation().robot_q[i] - pose[i]), cfg.reset.pose_noise + 1e-12);
    EXPECT_EQ(targets0[i], env->observation().robot_q[i]);
  }
  // After reset the episode runs again to its full length.
  auto again = RandomRollout(*env, 1, 60);
  env->Reset(77);
  EXPECT_EQ(RandomRollout(*env, 1, 60), again);
}

TEST(Env, RejectsBadInput) {
  auto obj = MakeBuiltinCabinet(Subcategory::kOneDoorLeft);
  EXPECT_FALSE(Env::Create(obj, Cfg(Task::kPullDrawer), 1).ok());  // drawer task on a door
  EXPECT_FALSE(Env::Create(nullptr, Cfg(Task::kCloseDoor), 1).ok());
  auto env = std::move(*Env::Create(obj, Cfg(Task::kCloseDoor, ControlMode::kJoint), 1));
  StepResult r;
  EXPECT_FALSE(env->Step(std::vector<double>(9, 0.0), &r).ok());
  std::vector<double> nan(kJointActionDim, 0.0);
  nan[3] = std::nan("");
  EXPECT_FALSE(env->Step(nan, &r).ok());
  EnvConfig short_ep = Cfg(Task::kCloseDoor, ControlMode::kJoint);
  short_ep.task.episode_length = 2;
  auto e2 = std::move(*Env::Create(obj, short_ep, 1));
  std::vector<double> z(kJointActionDim, 0.0);
  ASSERT_TRUE(e2->Step(z, &r).ok());
  EXPECT_FALSE(r.done);
  ASSERT_TRUE(e2->Step(z, &r).ok());
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(r.timeout);
  EXPECT_FALSE(e2->Step(z, &r).ok());
}

TEST(Env, BinaryGripperCommandsFullForceBySign) {
  auto obj = MakeBuiltinCabinet(Subcategory::kOneDoorLeft);
  for (bool binary : {false, true}) {
    EnvConfig cfg = Cfg(Task::kOpenDoor);
    cfg.control.binary_gripper = binary;
    auto env = std::move(*Env::Create(obj, cfg, 1));
    std::vector<double> a(kEeActionDim, 0.0);
    a[8] = -0.1;
    StepResult r;
    ASSERT_TRUE(env->Step(a, &r).ok());
    const std::vector<double> f = env->FullState();  // ..., finger actions (2), step, flags (2), time
    EXPECT_DOUBLE_EQ(f[f.size() - 6], binary ? -1.0 : -0.1);
    EXPECT_NEAR(r.terms.grip, binary ? 2.0 : 0.2, 1e-12);
  }
}

// physics.friction_model "anchored": a still, closed grasp restored where the
// scripted grasp-and-pull first opened the door keeps it open against the
// spring for a whole episode, on every built-in door (bench/sim/grasp_hold:
// with the regularized model 3 of the 4 close again).
TEST(Physics, AnchoredFrictionGraspHoldsTheDoorAgainstItsSpring) {
  for (Subcategory sub : kDoorSubs) {
    auto obj = std::shared_ptr<const assets::TaskObject>(MakeBuiltinCabinet(sub));
    EnvConfig cfg = Cfg(Task::kOpenDoor);
    cfg.physics.friction_model = "anchored";
    auto demo = RecordScriptedDemo(obj, cfg, 1);
    ASSERT_TRUE(demo.ok()) << demo.status();
    ASSERT_GE((*demo)->first_success_step, 0) << obj->id;
    EnvConfig longer = cfg;
    longer.task.episode_length = (*demo)->first_success_step + 193;
    auto env = std::move(*Env::Create(obj, longer, 1));
    ASSERT_TRUE(env->RestoreFullState((*demo)->states[(*demo)->first_success_step]).ok());
    std::vector<double> still(kEeActionDim, 0.0);
    still[8] = -1.0;
    StepResult r;
    double max_pen = 0;
    for (int k = 0; k < 192; ++k) {
      ASSERT_TRUE(env->Step(still, &r).ok());
      max_pen = std::max(max_pen, r.max_penetration_m);
    }
    EXPECT_GT(r.obs.q, cfg.task.success_threshold) << obj->id;
    EXPECT_LT(max_pen, 0.01) << obj->id;
  }
}

// control.ee_base_speed_mps: the end-effector mode's base targets move at
// a · that speed instead of a · action_scale.
TEST(Env, EndEffectorBaseSpeedScalesTheBaseTargets) {
  auto obj = MakeBuiltinCabinet(Subcategory::kOneDoorLeft);
  for (double speed : {0.0, 0.5}) {
    EnvConfig cfg = Cfg(Task::kOpenDoor);
    cfg.control.ee_base_speed_mps = speed;
    auto env = std::move(*Env::Create(obj, cfg, 1));
    const double before = env->pd_targets()[0];
    std::vector<double> a(kEeActionDim, 0.0);
    a[0] = 0.2;
    StepResult r;
    ASSERT_TRUE(env->Step(a, &r).ok());
    const double rate = speed > 0 ? speed : cfg.control.action_scale;
    EXPECT_NEAR(env->pd_targets()[0] - before, 0.2 * cfg.control.control_dt_s * rate, 1e-12) << speed;
  }
}

// ---------------------------------------------------------------- demo starts

TEST(DemoStarts, ScriptedDemoRestoresAndStartsEpisodesFromItsStates) {
  auto obj = std::shared_ptr<const assets::TaskObject>(MakeBuiltinCabinet(Subcategory::kOneDoorLeft));
  EnvConfig cfg = Cfg(Task::kOpenDoor);
  auto demo = RecordScriptedDemo(obj, cfg, 1);
  ASSERT_TRUE(demo.ok()) << demo.status();
  ASSERT_GT((*demo)->first_success_step, 0);
  ASSERT_EQ((*demo)->states.size(), static_cast<size_t>(cfg.task.episode_length));
  // Deterministic.
  auto again = RecordScriptedDemo(obj, cfg, 1);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->states, (*demo)->states);

  // RestoreFullState is FullState's inverse, and rejects what it cannot hold.
  auto env = std::move(*Env::Create(obj, cfg, 3));
  const std::vector<double>& mid = (*demo)->states[(*demo)->first_success_step];
  ASSERT_TRUE(env->RestoreFullState(mid).ok());
  EXPECT_EQ(env->FullState(), mid);
  EXPECT_EQ(env->step_count(), (*demo)->first_success_step);
  EXPECT_GT(env->observation().q, cfg.task.success_threshold);  // the door is open there
  EXPECT_FALSE(env->RestoreFullState(std::vector<double>(mid.begin(), mid.end() - 1)).ok());
  std::vector<double> bad = mid;
  bad[0] = std::nan("");
  EXPECT_FALSE(env->RestoreFullState(bad).ok());

  // share 1: every reset begins at a demo state within first success +
  // demo_tail_steps, runs episode_length steps from there, and says so in its
  // results; the draws are seeded (two envs, one seed, the same starts).
  cfg.reset.demo_start_share = 1.0;
  cfg.reset.demo_tail_steps = 4;
  auto a = std::move(*Env::Create(obj, cfg, 9));
  auto b = std::move(*Env::Create(obj, cfg, 9));
  a->SetDemoStarts(*demo);
  b->SetDemoStarts(*demo);
  std::set<int> starts;
  for (int k = 0; k < 12; ++k) {
    a->Reset();
    b->Reset();
    EXPECT_TRUE(a->episode_from_demo());
    EXPECT_EQ(a->FullState(), b->FullState());
    EXPECT_EQ(a->step_count(), 0);
    const std::vector<double> start = a->FullState();
    StepResult r;
    ASSERT_TRUE(a->Step(std::vector<double>(a->action_dim(), 0.0), &r).ok());
    EXPECT_TRUE(r.episode_from_demo);
    EXPECT_EQ(r.step, 1);
    const int t = r.episode_start_step;
    ASSERT_GE(t, 0);
    ASSERT_LE(t, (*demo)->first_success_step + 4);
    // The demo's state but for the step counter and the episode flag
    // (FullState's 4th- and 3rd-last entries).
    std::vector<double> want = (*demo)->states[t];
    want[want.size() - 4] = 0;
    want[want.size() - 3] = 0;
    EXPECT_EQ(start, want);
    starts.insert(t);
  }
  EXPECT_GT(starts.size(), 3u);
  // A window keeps the starts within its last steps.
  cfg.reset.demo_window_steps = 6;
  auto w = std::move(*Env::Create(obj, cfg, 9));
  w->SetDemoStarts(*demo);
  for (int k = 0; k < 8; ++k) {
    w->Reset();
    StepResult r;
    ASSERT_TRUE(w->Step(std::vector<double>(w->action_dim(), 0.0), &r).ok());
    EXPECT_GE(r.episode_start_step, (*demo)->first_success_step + 4 - 5);
    EXPECT_LE(r.episode_start_step, (*demo)->first_success_step + 4);
  }
  // share 0, or no demonstration: the method's reset.
  a->SetDemoStarts(nullptr);
  a->Reset();
  EXPECT_FALSE(a->episode_from_demo());
  EXPECT_EQ(a->step_count(), 0);

  // Joint control cannot drive the scripts.
  nlohmann::json j = Cfg(Task::kOpenDoor, ControlMode::kJoint).ToJson();
  j["reset"]["demo_start_share"] = 0.5;
  auto parsed = EnvConfig::FromJson(j);
  ASSERT_FALSE(parsed.ok());
  EXPECT_NE(std::string(parsed.status().message()).find("demo_start_share"), std::string::npos);
  EXPECT_FALSE(RecordScriptedDemo(obj, Cfg(Task::kOpenDoor, ControlMode::kJoint), 1).ok());
}

TEST(DemoStarts, StepperSharesOneDemoPerObjectAndSkipsObjectsTheScriptFails) {
  auto door = std::shared_ptr<const assets::TaskObject>(MakeBuiltinCabinet(Subcategory::kOneDoorRight));
  EnvConfig cfg = Cfg(Task::kOpenDoor);
  cfg.reset.demo_start_share = 1.0;
  cfg.task.success_threshold = 5.0;  // beyond any door's range: the script never succeeds
  auto never = Stepper::Create({door, door}, cfg, 1);
  ASSERT_TRUE(never.ok()) << never.status();
  EXPECT_EQ((*never)->demo_envs(), 0);
  (*never)->ResetAll();
  EXPECT_FALSE((*never)->env(0).episode_from_demo());
  cfg.task.success_threshold = EnvConfig::Defaults(Task::kOpenDoor).task.success_threshold;
  auto some = Stepper::Create({door, door, door}, cfg, 1);
  ASSERT_TRUE(some.ok()) << some.status();
  EXPECT_EQ((*some)->demo_envs(), 3);
  (*some)->ResetAll();
  for (int i = 0; i < 3; ++i) EXPECT_TRUE((*some)->env(i).episode_from_demo());
}

// ---------------------------------------------------------------- stepper

TEST(Stepper, ParallelEqualsSerialAndAutoResets) {
  auto a = MakeBuiltinCabinet(Subcategory::kOneDoorLeft);
  auto b = MakeBuiltinCabinet(Subcategory::kTwoDoorRight);
  std::vector<std::shared_ptr<const assets::TaskObject>> objs = {a, b, a, b};
  EnvConfig cfg = Cfg(Task::kCloseDoor, ControlMode::kJoint);
  cfg.task.episode_length = 20;
  StepperOptions one, two;
  two.threads = 2;
  auto s1 = std::move(*Stepper::Create(objs, cfg, 100, one));
  auto s2 = std::move(*Stepper::Create(objs, cfg, 100, two));
  auto ctl = MakeRandomController(8);
  std::vector<StepResult> r1, r2;
  for (int t = 0; t < 25; ++t) {
    std::vector<double> acts;
    for (int e = 0; e < 4; ++e) {
      auto x = ctl->Act(s1->env(e));
      acts.insert(acts.end(), x.begin(), x.end());
    }
    ASSERT_TRUE(s1->Step(acts, &r1).ok());
    ASSERT_TRUE(s2->Step(acts, &r2).ok());
    for (int e = 0; e < 4; ++e) {
      ASSERT_EQ(r1[e].obs.state, r2[e].obs.state) << "t " << t << " env " << e;
      ASSERT_EQ(r1[e].reward, r2[e].reward);
      EXPECT_EQ(r1[e].done, t == 19);
      EXPECT_EQ(r1[e].next_episode.has_value(), t == 19);
    }
  }
  EXPECT_EQ(s1->env(0).step_count(), 5);  // auto-reset at 20, then 5 more
  EXPECT_FALSE(s1->Step(std::vector<double>(3, 0.0), &r1).ok());
}

TEST(Episode, WritesJsonWithPosesPerStep) {
  auto obj = MakeBuiltinCabinet(Subcategory::kDrawerNoDoor);
  auto env = std::move(*Env::Create(obj, Cfg(Task::kPushDrawer), 1));
  auto ctl = MakeScriptedController(Script::kPush);
  auto rec = RunEpisode(*env, *ctl, 3);
  ASSERT_TRUE(rec.ok()) << rec.status();
  EXPECT_EQ(rec->steps.size(), 193u);
  const std::string path = ::testing::TempDir() + "/sim_episode.json";
  ASSERT_TRUE(WriteEpisode(*rec, path).ok());
  auto j = ReadEpisodeJson(path);
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ((*j)["steps"].size(), 193u);
  EXPECT_EQ((*j)["steps"][5]["links"].size(), env->robot().links.size());
  EXPECT_EQ((*j)["steps"][5]["part"].size(), 7u);
}

// The worker's env runner on a multi-task assignment: each slot runs its own
// task's env spec (open door starts closed, push drawer 0.2 m open) in the
// control mode of that spec, reports come in assignment order, and a slot
// naming a task without a spec fails the whole assignment, naming the slot.
// --record-episodes: each finished episode of a slot becomes one episode JSON
// (poses, terms, flags) that the renderer reads; a reset episode is not
// written; the limit holds.
// An assignment of `task` with one slot per id, all on `obj`, seeds
// seed_base + id * seed_step.
v1::Assignment OneObjectAssignment(v1::Task task, const assets::TaskObject& obj, const std::string& env_json,
                                   const std::vector<int>& ids, uint64_t seed_base, uint64_t seed_step = 1) {
  v1::Assignment a;
  a.set_assignment_version(1);
  a.set_task(task);
  a.set_env_config_json(env_json);
  for (int id : ids) {
    auto* s = a.add_slots();
    s->set_slot_id(id);
    s->set_object_id(obj.id);
    s->set_asset_hash(obj.content_hash);
    s->set_target_link(obj.target_link);
    s->set_seed(seed_base + seed_step * id);
  }
  return a;
}

TEST(EnvRunner, RecordsFinishedEpisodesUpToTheLimit) {
  auto door = Generated(Subcategory::kOneDoorLeft, 1);
  ASSERT_TRUE(door);
  const std::map<std::string, std::string> dirs = {{door->content_hash, door->asset_dir}};
  v1::Assignment a = OneObjectAssignment(
      v1::TASK_OPEN_DOOR, *door, R"({"control": {"mode": "end_effector"}, "task": {"episode_length": 3}})", {1, 2}, 10);
  const std::string dir = ::testing::TempDir() + "/recorded_episodes";
  std::filesystem::remove_all(dir);
  auto runner = MakeSimEnvRunner(1, EpisodeRecording{dir, 3});
  ASSERT_TRUE(runner->Configure(a, dirs).ok());
  std::vector<v1::EnvStep> reports;
  ASSERT_TRUE(runner->ResetAll(&reports).ok());
  const std::vector<float> act(2 * kJointActionDim, 0.0f);
  ASSERT_TRUE(runner->Step({1, 2}, act, {}, {}, &reports).ok());
  ASSERT_TRUE(runner->Step({1}, std::vector<float>(kJointActionDim, 0.0f), {2}, {}, &reports).ok());  // slot 2 reset
  for (int k = 0; k < 7; ++k) ASSERT_TRUE(runner->Step({1, 2}, act, {}, {}, &reports).ok());
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path().string());
  ASSERT_EQ(files.size(), 3u);  // slot 1: 3 episodes in 9 steps, slot 2: 2 in 7; the limit stops at 3
  for (const auto& f : files) {
    auto j = ReadEpisodeJson(f);
    ASSERT_TRUE(j.ok()) << j.status();
    ASSERT_EQ((*j)["steps"].size(), 4u) << f;  // the reset and 3 steps
    EXPECT_TRUE((*j)["steps"][3]["done"].get<bool>());
    EXPECT_TRUE((*j)["steps"][2].contains("grasped"));
    EXPECT_EQ((*j)["steps"][3]["links"].size(), (*j)["geometry"]["robot_links"].size());
  }
}

TEST(EnvRunner, MultiTaskAssignmentRunsEachSlotsTask) {
  auto door = Generated(Subcategory::kOneDoorLeft, 1);
  auto drawer = Generated(Subcategory::kDrawerNoDoor, 1);
  ASSERT_TRUE(door && drawer);
  const std::map<std::string, std::string> dirs = {{door->content_hash, door->asset_dir},
                                                   {drawer->content_hash, drawer->asset_dir}};
  v1::Assignment a;
  a.set_assignment_version(1);
  a.set_task(v1::TASK_OPEN_DOOR);
  a.set_env_config_json(R"({"control": {"mode": "joint"}})");
  auto* tc = a.add_task_env_configs();
  tc->set_task(v1::TASK_PUSH_DRAWER);
  tc->set_env_config_json(R"({"control": {"mode": "end_effector"}})");
  auto add_slot = [&](int id, const assets::TaskObject& obj, v1::Task task) {
    auto* s = a.add_slots();
    s->set_slot_id(id);
    s->set_object_id(obj.id);
    s->set_asset_hash(obj.content_hash);
    s->set_target_link(obj.target_link);
    s->set_seed(100 + id);
    s->set_task(task);
  };
  add_slot(7, *door, v1::TASK_UNSPECIFIED);
  add_slot(3, *drawer, v1::TASK_PUSH_DRAWER);
  add_slot(5, *door, v1::TASK_OPEN_DOOR);
  auto runner = MakeSimEnvRunner(1);
  ASSERT_TRUE(runner->Configure(a, dirs).ok());
  std::vector<v1::EnvStep> reports;
  ASSERT_TRUE(runner->ResetAll(&reports).ok());
  ASSERT_EQ(reports.size(), 3u);
  EXPECT_EQ(reports[0].slot_id(), 7);
  EXPECT_EQ(reports[1].slot_id(), 3);
  EXPECT_EQ(reports[2].slot_id(), 5);
  EXPECT_NEAR(reports[0].obs().joint_q(), 0.0, 0.02);
  EXPECT_NEAR(reports[1].obs().joint_q(), 0.2, 0.02);
  EXPECT_NEAR(reports[2].obs().joint_q(), 0.0, 0.02);
  // Full-size actions for all three (the drawer's end-effector mode reads fewer).
  std::vector<float> actions(3 * kJointActionDim, 0.0f);
  ASSERT_TRUE(runner->Step({3, 5, 7}, actions, {}, {}, &reports).ok());
  ASSERT_EQ(reports.size(), 3u);
  EXPECT_EQ(reports[0].slot_id(), 3);
  EXPECT_EQ(reports[1].slot_id(), 5);
  EXPECT_EQ(reports[2].slot_id(), 7);
  for (const auto& r : reports) EXPECT_TRUE(r.has_outcome());

  a.mutable_slots(1)->set_task(v1::TASK_PULL_DRAWER);
  const absl::Status bad = runner->Configure(a, dirs);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("slots[1].task"), std::string::npos) << bad;
  EXPECT_FALSE(runner->Step({3}, std::vector<float>(kJointActionDim, 0.0f), {}, {}, &reports).ok());
  a.mutable_slots(1)->set_task(v1::TASK_PUSH_DRAWER);
  a.mutable_task_env_configs(0)->set_env_config_json(R"({"task": 3})");
  const absl::Status bad_spec = runner->Configure(a, dirs);
  EXPECT_NE(bad_spec.message().find("task_env_configs[0].env_config_json: task must be an object"), std::string::npos)
      << bad_spec;
}

}  // namespace
}  // namespace e2eaff::sim

namespace e2eaff::sim {
namespace {

// Actions.scripted (the scripted warm start): the runner applies each slot's
// scripted controller instead of the sent action and reports it, padded to
// the wire width; the script starts afresh with each episode and opens the
// drawer; joint mode is refused, naming the mode.
TEST(EnvRunner, ScriptedStepsApplyAndReportTheScriptsActions) {
  auto drawer = Generated(Subcategory::kDrawerNoDoor, 1);
  ASSERT_TRUE(drawer);
  const std::map<std::string, std::string> dirs = {{drawer->content_hash, drawer->asset_dir}};
  v1::Assignment a = OneObjectAssignment(
      v1::TASK_PULL_DRAWER, *drawer,
      R"({"control": {"mode": "end_effector"}, "placement": {"handle_height_m": 0.72, "reach_m": 0.55}})", {4}, 17);
  auto runner = MakeSimEnvRunner(1);
  ASSERT_TRUE(runner->Configure(a, dirs).ok());
  std::vector<v1::EnvStep> reports;
  ASSERT_TRUE(runner->ResetAll(&reports).ok());
  const std::vector<float> zeros(kJointActionDim, 0.0f);
  bool success = false, any_nonzero = false;
  float max_q = 0;
  for (int k = 0; k < 200 && !success; ++k) {
    ASSERT_TRUE(runner->Step({4}, zeros, {}, {true, 1.f}, &reports).ok());
    ASSERT_EQ(reports.size(), 1u);
    const v1::EnvStep& e = reports[0];
    ASSERT_EQ(e.scripted_action_size(), kJointActionDim);
    EXPECT_TRUE(e.script_applied());
    for (int i = 0; i < kJointActionDim; ++i) {
      EXPECT_LE(std::fabs(e.scripted_action(i)), 1.0f);
      any_nonzero |= e.scripted_action(i) != 0.0f;
    }
    success = e.success();
    max_q = std::max(max_q, e.obs().joint_q());
  }
  EXPECT_TRUE(any_nonzero);
  EXPECT_TRUE(success) << "the scripted pull should open the drawer; max q " << max_q;
  // Unscripted steps report no scripted action.
  ASSERT_TRUE(runner->Step({4}, zeros, {}, {}, &reports).ok());
  EXPECT_EQ(reports[0].scripted_action_size(), 0);
  // Share 0 (DAgger's end): the sent action is applied, the script labels it.
  ASSERT_TRUE(runner->Step({}, {}, {4}, {}, &reports).ok());
  bool labelled = false;
  for (int k = 0; k < 40; ++k) {
    ASSERT_TRUE(runner->Step({4}, zeros, {}, {true, 0.f}, &reports).ok());
    EXPECT_FALSE(reports[0].script_applied());
    ASSERT_EQ(reports[0].scripted_action_size(), kJointActionDim);
    for (float v : reports[0].scripted_action()) labelled |= v != 0.0f;
    EXPECT_LT(reports[0].obs().joint_q(), 0.02f) << "zero actions should not open the drawer";
  }
  EXPECT_TRUE(labelled);

  a.set_env_config_json(R"({"control": {"mode": "joint"}})");
  ASSERT_TRUE(runner->Configure(a, dirs).ok());
  ASSERT_TRUE(runner->ResetAll(&reports).ok());
  const absl::Status joint = runner->Step({4}, zeros, {}, {true, 1.f}, &reports);
  EXPECT_EQ(joint.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(joint.message().find("end_effector"), std::string::npos) << joint;
}

// reset.stagger_first_episode: each slot's first episode starts at its own
// seeded step, so the slots no longer end their episodes together; later
// episodes have the full length.
TEST(EnvRunner, StaggeredFirstEpisodesEndAtDifferentSteps) {
  auto drawer = Generated(Subcategory::kDrawerNoDoor, 1);
  ASSERT_TRUE(drawer);
  const std::map<std::string, std::string> dirs = {{drawer->content_hash, drawer->asset_dir}};
  const std::vector<int> ids = {0, 1, 2, 3, 4, 5};
  v1::Assignment a = OneObjectAssignment(
      v1::TASK_PULL_DRAWER, *drawer, R"({"task": {"episode_length": 12}, "reset": {"stagger_first_episode": true}})",
      ids, 1000, 17);
  auto runner = MakeSimEnvRunner(1);
  ASSERT_TRUE(runner->Configure(a, dirs).ok());
  std::vector<v1::EnvStep> reports;
  ASSERT_TRUE(runner->ResetAll(&reports).ok());
  const std::vector<float> zeros(ids.size() * kJointActionDim, 0.0f);
  std::map<int, std::vector<int>> done_at;  // slot -> steps at which an episode ended
  for (int t = 1; t <= 30; ++t) {
    ASSERT_TRUE(runner->Step(ids, zeros, {}, {}, &reports).ok());
    for (const auto& e : reports)
      if (e.done()) done_at[e.slot_id()].push_back(t);
  }
  std::set<int> first;
  for (int id : ids) {
    ASSERT_GE(done_at[id].size(), 2u) << id;
    EXPECT_LE(done_at[id][0], 12) << id;
    EXPECT_EQ(done_at[id][1] - done_at[id][0], 12) << id;
    first.insert(done_at[id][0]);
  }
  EXPECT_GE(first.size(), 3u) << "first episodes should end at different steps";
}

}  // namespace
}  // namespace e2eaff::sim
