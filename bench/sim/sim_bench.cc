// Prints control steps per second of the simulator (not a test).
//
//   build/bench/sim/sim_bench [--steps N] [--envs E] [--threads T] [--substeps K[,K...]] [--ftz]
//
// --substeps runs the single-env table once per physics-substep count (the
// shipped configs use 17), so the speed/penetration trade-off of a larger
// physics step is measured in one run.
// For each task: one env on one thread with (a) random joint-mode actions
// (the method's action integration; contacts only when the arm hits the
// cabinet) and (b) the scripted end-effector controller (push for the close
// tasks, grasp-and-pull for the open ones; in contact most of the time).
// Reports the split physics / per-step outputs and contact pairs per physics
// step; then E envs on a Stepper with 1 and T threads.
// --ftz runs every single-env row a second time with subnormal floats
// flushed to zero (MXCSR FTZ + DAZ) and prints the ratio: a rate that
// depends on subnormal arithmetic shows here (the results differ slightly).
#include <xmmintrin.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "sim_worker/builtin_objects.h"
#include "sim_worker/controllers.h"
#include "sim_worker/stepper.h"

using namespace e2eaff;
using Clock = std::chrono::steady_clock;

namespace {

struct Run {
  double steps_per_s = 0, physics_frac = 0, contacts_per_substep = 0, max_pen_mm = 0;
};

Run RunOne(sim::Task task, bool scripted, int steps, int substeps, bool meshes = false) {
  auto obj = sim::MakeBuiltinCabinet(sim::IsDoorTask(task) ? assets::Subcategory::kOneDoorLeft
                                                           : assets::Subcategory::kDrawerNoDoor);
  sim::EnvConfig cfg = sim::EnvConfig::Defaults(task);
  if (scripted) cfg.control.mode = sim::ControlMode::kEndEffector;
  if (meshes) cfg.physics.collision_source = "meshes";
  cfg.physics.substeps = substeps;
  auto env = std::move(*sim::Env::Create(obj, cfg, 7));
  std::unique_ptr<sim::Controller> ctl =
      scripted ? sim::MakeScriptedController(sim::DefaultScript(task)) : sim::MakeRandomController(3);
  sim::StepResult r;
  long contacts = 0;
  double max_pen = 0;
  const auto t0 = Clock::now();
  for (int i = 0; i < steps; ++i) {
    if (env->step_count() >= cfg.task.episode_length) {
      env->Reset();
      ctl->Reset();
    }
    auto a = ctl->Act(*env);
    if (!env->Step(a, &r).ok()) std::abort();
    contacts += r.num_contacts;
    max_pen = std::max(max_pen, r.max_penetration_m);
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  Run out;
  out.steps_per_s = steps / dt;
  const auto& tm = env->timing();
  out.physics_frac = tm.physics_s / (tm.physics_s + tm.outputs_s);
  out.contacts_per_substep = static_cast<double>(contacts) / (steps * cfg.physics.substeps);
  out.max_pen_mm = max_pen * 1e3;
  return out;
}

double RunStepper(int envs, int threads, int steps) {
  std::vector<std::shared_ptr<const assets::TaskObject>> objs;
  auto a = sim::MakeBuiltinCabinet(assets::Subcategory::kOneDoorLeft);
  auto b = sim::MakeBuiltinCabinet(assets::Subcategory::kTwoDoorRight);
  for (int i = 0; i < envs; ++i) objs.push_back(i % 2 ? b : a);
  sim::StepperOptions opt;
  opt.threads = threads;
  auto st = std::move(*sim::Stepper::Create(objs, sim::EnvConfig::Defaults(sim::Task::kCloseDoor), 11, opt));
  auto ctl = sim::MakeRandomController(5);
  std::vector<double> actions(static_cast<size_t>(envs) * st->action_dim());
  std::vector<sim::StepResult> res;
  const auto t0 = Clock::now();
  for (int i = 0; i < steps; ++i) {
    for (int e = 0; e < envs; ++e) {
      auto act = ctl->Act(st->env(e));
      std::copy(act.begin(), act.end(), actions.begin() + static_cast<long>(e) * st->action_dim());
    }
    if (!st->Step(actions, &res).ok()) std::abort();
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  return static_cast<double>(steps) * envs / dt;
}

// Sets flush-to-zero and denormals-are-zero for this thread; returns the
// previous MXCSR, for RestoreCsr.
unsigned SetFlushToZero() {
  constexpr unsigned kFtzDaz = 0x8040;
  const unsigned before = _mm_getcsr();
  _mm_setcsr(before | kFtzDaz);
  return before;
}

int Usage(const char* why) {
  std::fprintf(stderr, "sim_bench: %s\nusage: sim_bench [--steps N] [--envs E] [--threads T] [--substeps K[,K...]] [--ftz]\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 2000, envs = 8, threads = 2;
  bool ftz = false;
  std::vector<int> substeps = {sim::EnvConfig::Defaults(sim::Task::kCloseDoor).physics.substeps};
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") return Usage("benchmark of the simulator (not a test)");
    if (flag == "--ftz") {  // takes no value
      ftz = true;
      --i;
      continue;
    }
    if (i + 1 >= argc) return Usage(("missing value after " + flag).c_str());
    const char* v = argv[i + 1];
    if (flag == "--steps") steps = std::atoi(v);
    else if (flag == "--envs") envs = std::atoi(v);
    else if (flag == "--threads") threads = std::atoi(v);
    else if (flag == "--substeps") {
      substeps.clear();
      for (const char* p = v; *p;) {
        char* end = nullptr;
        const long k = std::strtol(p, &end, 10);
        if (end == p || k < 1 || k > 1000) return Usage("--substeps: expected a comma list of integers in [1, 1000]");
        substeps.push_back(static_cast<int>(k));
        p = *end == ',' ? end + 1 : end;
        if (*end && *end != ',') return Usage("--substeps: expected a comma list of integers in [1, 1000]");
      }
    } else {
      return Usage(("unknown flag " + flag).c_str());
    }
  }
  if (steps < 1 || envs < 1 || threads < 1) return Usage("--steps, --envs and --threads must be >= 1");
  const sim::Task tasks[] = {sim::Task::kCloseDoor, sim::Task::kOpenDoor, sim::Task::kPushDrawer,
                             sim::Task::kPullDrawer};
  for (int k : substeps) {
    std::printf("one env, one thread, %d control steps (%d physics steps of %.3f ms each)\n", steps, k,
                1e3 / (60.0 * k));
    std::printf("%-12s %-9s %12s %9s %14s %10s\n", "task", "actions", "ctrl_steps/s", "physics%",
                "contacts/step", "max_pen_mm");
    for (auto t : tasks) {
      for (int scripted = 0; scripted < 2; ++scripted) {
        Run r = RunOne(t, scripted, steps, k);
        std::printf("%-12s %-9s %12.0f %8.1f%% %14.2f %10.2f", sim::TaskName(t),
                    scripted ? "scripted" : "random", r.steps_per_s, 100 * r.physics_frac,
                    r.contacts_per_substep, r.max_pen_mm);
        if (ftz) {
          const unsigned csr = SetFlushToZero();
          const Run f = RunOne(t, scripted, steps, k);
          _mm_setcsr(csr);
          std::printf("  ftz %6.0f (x%.2f)", f.steps_per_s, f.steps_per_s / r.steps_per_s);
        }
        std::printf("\n");
      }
    }
    Run r = RunOne(sim::Task::kPushDrawer, true, steps, k, true);
    std::printf("%-12s %-9s %12.0f %8.1f%% %14.2f %10.2f  (triangle-mesh collision)\n", "push_drawer",
                "scripted", r.steps_per_s, 100 * r.physics_frac, r.contacts_per_substep, r.max_pen_mm);
  }
  const double s1 = RunStepper(envs, 1, steps / envs * 2);
  const double sT = RunStepper(envs, threads, steps / envs * 2);
  std::printf("stepper close_door random, %d envs: 1 thread %.0f env-steps/s, %d threads %.0f env-steps/s (x%.2f)\n",
              envs, s1, threads, sT, sT / s1);
  return 0;
}
