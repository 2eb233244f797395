// Does a closed grasp hold an opened door against its spring? (not a test)
//
//   build/bench/sim/grasp_hold [--steps N] [--friction MU] [--effort N]
//                              [--friction-model regularized|anchored] [--noise SIGMA]
//                              [--base-noise SIGMA (default: --noise)] [--ee-scale S]
//                              [--base-speed MPS]   (control.ee_base_speed_mps)   (S × the end-effector speed limits, after the script ran)
//
// For each door subcategory (built-in cabinets) the task's scripted
// grasp-and-pull runs once (env seed 1); its state at the first step the
// success criterion holds is restored into an env with a longer episode,
// and the hand is then kept still (zero twist) with the gripper closed
// (value −1) for N control steps (default 192, one episode); --noise adds
// seeded Gaussian noise of that std to every action entry (the policy's
// exploration: init_log_std −0.5 is σ 0.61, −1.2 is 0.30). Printed: q
// every 24 steps, the steps the grasp flag held, and whether q still
// exceeds the success threshold at the end (what the training success EMA
// asks of every opening episode, method.md §2).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sim_worker/builtin_objects.h"
#include "sim_worker/demo_starts.h"
#include "sim_worker/env.h"

using namespace e2eaff;

int main(int argc, char** argv) {
  int steps = 192;
  double friction = -1, effort = -1;
  std::string model;
  double noise = 0.0, ee_scale = 1.0, base_noise = -1.0, base_speed = 0.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--steps")) steps = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--friction")) friction = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--effort")) effort = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--friction-model")) model = argv[i + 1];
    else if (!std::strcmp(argv[i], "--noise")) noise = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--ee-scale")) ee_scale = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--base-noise")) base_noise = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--base-speed")) base_speed = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "usage: grasp_hold [--steps N] [--friction MU] [--effort N] [--friction-model M] [--noise SIGMA] [--base-noise SIGMA] [--ee-scale S] [--base-speed MPS]\n");
      return 2;
    }
  }
  sim::EnvConfig cfg = sim::EnvConfig::Defaults(sim::Task::kOpenDoor);
  cfg.control.mode = sim::ControlMode::kEndEffector;
  if (friction >= 0) cfg.physics.friction = friction;
  if (effort >= 0) cfg.control.finger_effort_n = effort;
  if (!model.empty()) cfg.physics.friction_model = model;
  cfg.control.ee_base_speed_mps = base_speed;
  std::printf("friction %.2f (%s), finger effort %.0f N, %d steps held still, gripper closed, noise %.2f\n",
              cfg.physics.friction, cfg.physics.friction_model.c_str(), cfg.control.finger_effort_n, steps, noise);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int held = 0, cases = 0;
  for (auto sub : {assets::Subcategory::kOneDoorLeft, assets::Subcategory::kOneDoorRight,
                   assets::Subcategory::kTwoDoorLeft, assets::Subcategory::kTwoDoorRight}) {
    std::shared_ptr<const assets::TaskObject> obj = sim::MakeBuiltinCabinet(sub);
    auto demo = sim::RecordScriptedDemo(obj, cfg, 1);
    if (!demo.ok()) {
      std::fprintf(stderr, "grasp_hold: %s\n", std::string(demo.status().message()).c_str());
      return 1;
    }
    if ((*demo)->first_success_step < 0) {
      std::printf("%-16s the script does not open it\n", obj->id.c_str());
      continue;
    }
    sim::EnvConfig longer = cfg;
    longer.control.ee_max_linear_mps *= ee_scale;
    longer.control.ee_max_angular_rps *= ee_scale;
    longer.task.episode_length = (*demo)->first_success_step + steps + 1;
    auto env = sim::Env::Create(obj, longer, 1);
    if (!env.ok() || !(*env)->RestoreFullState((*demo)->states[(*demo)->first_success_step]).ok()) {
      std::fprintf(stderr, "grasp_hold: cannot restore the demonstration state of %s\n", obj->id.c_str());
      return 1;
    }
    const double q_start = (*env)->observation().q;
    std::vector<double> a(sim::kEeActionDim, 0.0);
    a[8] = -1.0;
    sim::StepResult r;
    int grasped = 0;
    std::string trace;
    for (int k = 1; k <= steps; ++k) {
      std::vector<double> act = a;
      if (noise > 0 || base_noise > 0) {
        for (size_t d = 0; d < act.size(); ++d) act[d] += (d < 2 && base_noise >= 0 ? base_noise : noise) * gauss(rng);
      }
      if (!(*env)->Step(act, &r).ok()) return 1;
      grasped += r.grasped ? 1 : 0;
      if (k % 24 == 0) trace += " " + std::to_string(r.obs.q).substr(0, 5);
    }
    const bool ok = r.obs.q > cfg.task.success_threshold;
    held += ok ? 1 : 0;
    ++cases;
    std::printf("%-16s success at script step %3d, q from %.3f:%s | grasped %3d/%d | %s\n", obj->id.c_str(),
                (*demo)->first_success_step, q_start, trace.c_str(), grasped, steps,
                ok ? "held" : "lost");
  }
  std::printf("held %d of %d\n", held, cases);
  return 0;
}
