// Bytes on the wire per environment step: the serialized size of the
// Learner.Rollout messages for typical reports (every field populated with
// non-zero values, as the simulator sends them), and of the actions answer.
//
//   ./build/bench/server/wire_size_bench
#include <cstdio>

#include "e2eaff/v1/learner.pb.h"

namespace {

void FillPose(e2eaff::v1::Pose* p, float s) {
  p->set_px(0.1f * s); p->set_py(-0.2f * s); p->set_pz(0.7f + s);
  p->set_qw(0.7071f); p->set_qx(0.01f * s); p->set_qy(-0.7071f); p->set_qz(0.02f);
}

void FillObs(e2eaff::v1::EnvObservation* o) {
  for (int i = 0; i < 43; ++i) o->add_state(0.01f * (i + 1));
  FillPose(o->mutable_object_pose(), 1); FillPose(o->mutable_part_pose(), 2);
  FillPose(o->mutable_hand_pose(), 3); FillPose(o->mutable_finger1_pose(), 4);
  FillPose(o->mutable_finger2_pose(), 5);
  o->set_root_x(0.6f); o->set_root_y(0.01f); o->set_root_z(0.4f);
  o->set_hand_tip_x(0.2f); o->set_hand_tip_y(-0.1f); o->set_hand_tip_z(0.5f);
  o->set_joint_q(0.15f); o->set_joint_qdot(-0.02f);
}

e2eaff::v1::EnvStep Step(int contacts, bool done) {
  e2eaff::v1::EnvStep e;
  e.set_slot_id(17); e.set_episode_step(done ? 0 : 95);
  FillObs(e.mutable_obs());
  e.set_has_outcome(true); e.set_reward(-1.25f); e.set_success(false);
  e.set_done(done); e.set_timeout(done);
  if (done) FillObs(e.mutable_terminal());
  if (contacts > 0) {
    auto* c = e.mutable_contacts_in_part();
    c->add_shape(contacts); c->add_shape(3);
    for (int i = 0; i < 3 * contacts; ++i) c->add_values(0.01f * (i + 1));
  }
  return e;
}

}  // namespace

int main() {
  const int envs = 16;
  std::printf("per environment step (EnvStep, serialized):\n");
  std::printf("  no contact            %4zu bytes\n", Step(0, false).ByteSizeLong());
  std::printf("  3 contacts            %4zu bytes\n", Step(3, false).ByteSizeLong());
  std::printf("  episode end (+terminal) %4zu bytes (once per 192 steps)\n", Step(0, true).ByteSizeLong());
  e2eaff::v1::WorkerMessage msg;
  msg.set_worker_id("w12");
  for (int i = 0; i < envs; ++i) *msg.mutable_step()->add_envs() = Step(i % 4 == 0 ? 3 : 0, false);
  std::printf("WorkerMessage of %d envs: %zu bytes = %.0f bytes/env step\n", envs, msg.ByteSizeLong(),
              double(msg.ByteSizeLong()) / envs);
  e2eaff::v1::ServerMessage out;
  auto* a = out.mutable_actions();
  a->set_policy_version(1234);
  for (int i = 0; i < envs; ++i) a->add_slot_ids(i + 100);
  a->mutable_actions()->add_shape(envs); a->mutable_actions()->add_shape(11);
  for (int i = 0; i < envs * 11; ++i) a->mutable_actions()->add_values(0.1f);
  std::printf("Actions for %d envs: %zu bytes = %.0f bytes/env step\n", envs, out.ByteSizeLong(),
              double(out.ByteSizeLong()) / envs);
  std::printf("for comparison, one 2112-point cloud with 6 float channels: %d bytes\n", 2112 * 6 * 4);
  return 0;
}
