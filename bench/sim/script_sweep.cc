// Success table of the scripted end-effector controllers on generated
// cabinets (not a test): for each script and subcategory, one 192-step
// episode per generator seed, printing the maximum opening q (minimum for
// the close tasks) and whether the task's success criterion held at some
// step, the success count over the generated seeds and the deepest
// penetration of the row.
//
//   build/bench/sim/script_sweep [--seeds N] [--length L] [--out DIR]
//                                [--only push|grasp_pull|grasp_pull_feedback|hook_pull]
//                                [--builtin] [--slip]
//                                [--trace SCRIPT SUB SEED]
//
// --builtin adds the built-in cabinet as a first column (not counted);
// --slip prints max_q/final q/slip, the slip being the largest motion (cm) of the
// finger midpoint in the part frame during the pull phase; --trace prints
// one episode step by step (SEED 0 = the built-in cabinet).
//
// Generated objects (bar handles on the target part, as in
// tests/sim_worker) are written under DIR (default /tmp/script_sweep) as
// gen_<sub>_<seed>, so a case can be replayed with `e2eaff-sim episode
// --object DIR/gen_<sub>_<seed> ...`. The env seed is 1 (as in the tests).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "sim_worker/builtin_objects.h"
#include "sim_worker/controllers.h"
#include "sim_worker/env.h"

using namespace e2eaff;

namespace {

std::shared_ptr<const assets::TaskObject> Generated(assets::Subcategory sub, uint64_t seed,
                                                    const std::string& root) {
  auto obj = sim::MakeGeneratedBarCabinet(sub, seed, root);
  if (!obj.ok()) {
    std::fprintf(stderr, "script_sweep: %s\n", std::string(obj.status().message()).c_str());
    return nullptr;
  }
  return *obj;
}

// Per-step trace of one episode: controller phase, control point (hand +
// 0.10 z) relative to the handle in (front normal, bar, world z), hand z axis,
// normalised arm joints, q, contacts.
int Trace(const std::string& script_name, int sub, int seed, int length, const std::string& out) {
  auto script = sim::ParseScript(script_name);
  if (!script.ok()) return 2;
  auto obj = seed == 0 ? std::shared_ptr<const assets::TaskObject>(
                             sim::MakeBuiltinCabinet(static_cast<assets::Subcategory>(sub)))
                       : Generated(static_cast<assets::Subcategory>(sub), seed, out);
  if (!obj) return 1;
  const bool door = obj->joint_kind == assets::JointKind::kRevolute;
  const sim::Task task = script_name == "push" ? (door ? sim::Task::kCloseDoor : sim::Task::kPushDrawer)
                                               : (door ? sim::Task::kOpenDoor : sim::Task::kPullDrawer);
  sim::EnvConfig cfg = sim::EnvConfig::Defaults(task);
  cfg.control.mode = sim::ControlMode::kEndEffector;
  cfg.task.episode_length = length;
  auto env = std::move(*sim::Env::Create(obj, cfg, 1));
  auto ctl = sim::MakeScriptedController(*script);
  sim::StepResult r;
  for (int t = 0; t < length; ++t) {
    const int phase = ctl->phase();
    auto a = ctl->Act(*env);
    if (!env->Step(a, &r).ok()) return 1;
    const Eigen::Vector3d n = sim::PartFrontNormal(*env), bar = sim::HandleBarAxis(*env);
    const Eigen::Matrix3d R = r.obs.hand.rotation.toRotationMatrix();
    const Eigen::Vector3d cp = r.obs.hand.position + 0.10 * R.col(2) - env->handle_in_world();
    std::printf("%3d ph%d q=%.3f cp=(n %+.3f b %+.3f z %+.3f yh %+.3f) zh=(%+.2f %+.2f %+.2f) j=", t + 1, phase,
                r.obs.q, cp.dot(n), cp.dot(bar), cp.z(), cp.dot(R.col(1)), R(0, 2), R(1, 2), R(2, 2));
    for (int i = 0; i < 9; ++i) std::printf("%+.2f ", r.obs.state[i]);
    std::printf("a=(%+.2f %+.2f %+.2f) fw=%.3f", a[2], a[3], a[4], r.obs.robot_q[9] + r.obs.robot_q[10]);
    for (size_t k = 0; k < r.contacts.size() && k < 2; ++k) {
      const auto& c = r.contacts[k];
      std::printf(" c%d(%+.3f %+.3f %+.3f %.0fN)", static_cast<int>(c.part), c.point_in_part.x(),
                  c.point_in_part.y(), c.point_in_part.z(), c.normal_force_n);
    }
    const Eigen::Vector3d mid = r.obs.part.ToIsometry().inverse() *
                                (0.5 * (r.obs.finger1.position + r.obs.finger2.position));
    std::printf(" v=(%+.3f %+.3f %+.3f) w=(%+.2f %+.2f %+.2f)", r.obs.state[27], r.obs.state[28], r.obs.state[29], a[5], a[6], a[7]);
    std::printf(" nc=%d mid=(%+.3f %+.3f %+.3f)\n", r.num_contacts, mid.x(), mid.y(), mid.z());
  }
  std::printf("max q %.3f\n", r.obs.q);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int seeds = 8, length = 192;
  std::string out = "/tmp/script_sweep", only;
  std::string trace_script;
  int trace_sub = -1, trace_seed = -1;
  bool show_slip = false, with_builtin = false;
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--seeds") && has) seeds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--length") && has) length = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--out") && has) out = argv[++i];
    else if (!std::strcmp(argv[i], "--only") && has) only = argv[++i];
    else if (!std::strcmp(argv[i], "--slip")) show_slip = true;
    else if (!std::strcmp(argv[i], "--builtin")) with_builtin = true;
    else if (!std::strcmp(argv[i], "--trace") && i + 3 < argc) {
      trace_script = argv[++i];
      trace_sub = std::atoi(argv[++i]);
      trace_seed = std::atoi(argv[++i]);
    }
    else {
      std::fprintf(stderr, "usage: %s [--seeds N] [--length L] [--out DIR] [--only SCRIPT]\n", argv[0]);
      return 2;
    }
  }
  if (!trace_script.empty()) return Trace(trace_script, trace_sub, trace_seed, length, out);
  struct Case { const char* script; sim::Task task; std::vector<assets::Subcategory> subs; };
  using S = assets::Subcategory;
  const std::vector<S> doors = {S::kOneDoorLeft, S::kOneDoorRight, S::kTwoDoorLeft, S::kTwoDoorRight};
  const std::vector<S> drawers = {S::kDrawerNoDoor, S::kDrawerWithDoor};
  const std::vector<Case> cases = {
      {"hook_pull", sim::Task::kPullDrawer, drawers}, {"grasp_pull", sim::Task::kPullDrawer, drawers},
      {"grasp_pull", sim::Task::kOpenDoor, doors},    {"hook_pull", sim::Task::kOpenDoor, doors},
      {"grasp_pull_feedback", sim::Task::kPullDrawer, drawers},
      {"grasp_pull_feedback", sim::Task::kOpenDoor, doors},
      {"push", sim::Task::kPushDrawer, drawers},
      {"push", sim::Task::kCloseDoor, doors}};
  std::printf("%-10s %-12s %4s  max_q per seed 1..%d  (* = success)\n", "script", "task", "sub", seeds);
  for (const Case& c : cases) {
    if (!only.empty() && only != c.script) continue;
    const sim::Script script = *sim::ParseScript(c.script);
    for (S sub : c.subs) {
      std::printf("%-10s %-12s %4d ", c.script, sim::TaskName(c.task), static_cast<int>(sub));
      int ok = 0;
      double row_pen = 0;
      for (int seed = with_builtin ? 0 : 1; seed <= seeds; ++seed) {
        auto obj = seed == 0 ? std::shared_ptr<const assets::TaskObject>(sim::MakeBuiltinCabinet(sub))
                             : Generated(sub, seed, out);
        if (!obj) { std::printf("  gen-fail"); continue; }
        sim::EnvConfig cfg = sim::EnvConfig::Defaults(c.task);
        cfg.control.mode = sim::ControlMode::kEndEffector;
        cfg.task.episode_length = length;
        auto env = sim::Env::Create(obj, cfg, 1);
        if (!env.ok()) { std::printf("  env-fail"); continue; }
        auto ctl = sim::MakeScriptedController(script);
        sim::StepResult r;
        double max_q = -1e9, min_q = 1e9, max_slip = 0;
        bool success = false;
        // Slip: finger midpoint in the part frame, from the first pull step.
        Eigen::Vector3d mid0 = Eigen::Vector3d::Zero();
        bool pulling = false;
        for (int t = 0; t < length; ++t) {
          auto a = ctl->Act(**env);
          if (!(*env)->Step(a, &r).ok()) break;
          const Eigen::Vector3d mid = r.obs.part.ToIsometry().inverse() *
                                      (0.5 * (r.obs.finger1.position + r.obs.finger2.position));
          if (!pulling && ctl->phase() == 3) pulling = true, mid0 = mid;
          if (pulling) max_slip = std::max(max_slip, (mid - mid0).norm());
          max_q = std::max(max_q, r.obs.q);
          min_q = std::min(min_q, r.obs.q);
          row_pen = std::max(row_pen, r.max_penetration_m);
          success |= r.success;
        }
        ok += success && seed > 0;
        if (show_slip && !sim::IsCloseTask(c.task))
          std::printf(" %5.3f/%5.3f/%4.1f%s", max_q, r.obs.q, 100 * max_slip, success ? "*" : " ");
        else
          std::printf(" %6.3f%s", sim::IsCloseTask(c.task) ? min_q : max_q, success ? "*" : " ");
      }
      std::printf("   %d/%d  pen %.1f mm\n", ok, seeds, 1e3 * row_pen);
      std::fflush(stdout);
    }
  }
  return 0;
}
