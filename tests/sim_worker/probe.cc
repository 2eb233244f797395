#include <iostream>
#include "sim_worker/builtin_objects.h"
#include "sim_worker/controllers.h"
#include "sim_worker/env.h"
using namespace e2eaff;
int main(int argc, char** argv) {
  auto obj = sim::MakeBuiltinCabinet(assets::Subcategory::kOneDoorLeft);
  sim::EnvConfig cfg = sim::EnvConfig::Defaults(sim::Task::kOpenDoor);
  cfg.control.mode = sim::ControlMode::kEndEffector;
  cfg.reset.pose_noise = 0;
  cfg.task.episode_length = 400;
  auto env = *sim::Env::Create(obj, cfg, 1);
  // Door panel point in world: part frame (0.02, 0.25, 0.45) (left of the bar).
  Eigen::Vector3d target = env->observation().part.ToIsometry() * Eigen::Vector3d(-0.05, 0.25, 0.45);
  auto ctl = sim::MakeRamController(target, -1.0);
  sim::StepResult r;
  for (int t = 0; t < 120; ++t) {
    auto a = ctl->Act(*env);
    if (!env->Step(a, &r).ok()) return 1;
    double f = 0; for (auto& c : r.contacts) f += c.normal_force_n;
    if (t % 6 == 0) std::cout << t << " tip " << r.obs.hand_tip.position.transpose() << " q " << r.obs.q << " pen " << r.max_penetration_m << " nc " << r.num_contacts << " fn " << f << " tgt " << env->pd_targets()[5] - r.obs.robot_q[5] << "\n";
  }
}
