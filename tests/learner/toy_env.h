// A deterministic toy "simulator" for learner tests and benches: a box
// cabinet whose target panel rotates about a hinge, a point hand driven by
// actions 0..2, two finger points beside it. Not physics — just enough to
// drive the Trainer protocol with real poses, contacts, rewards and episodes.
#pragma once

#include <cmath>
#include <vector>

#include "learner/config.h"
#include "learner/trainer.h"

namespace e2eaff::learner::testing {

inline geometry::LabeledCloud ToyCloud(int n, float seed_shift = 0.f) {
  geometry::LabeledCloud c;
  // Fixed body: points on a 0.4 m box face at x = -0.2; target panel (part
  // frame, hinge at origin, panel along +y) in x = 0.
  for (int i = 0; i < n; ++i) {
    const float u = std::fmod(0.6180339f * i + seed_shift, 1.f), v = std::fmod(0.4142135f * i * 1.3f, 1.f);
    if (i % 2 == 0) {
      c.points.emplace_back(-0.2f, 0.4f * u - 0.2f, 0.4f * v);
      c.on_target.push_back(0);
    } else {
      c.points.emplace_back(0.01f * v, 0.3f * u, 0.4f * v);
      c.on_target.push_back(1);
    }
  }
  return c;
}

inline FingerClouds ToyFingers(int n) {
  FingerClouds f;
  for (int i = 0; i < n; ++i) {
    f.finger1.emplace_back(0.f, 0.f, 0.005f * i);
    f.finger2.emplace_back(0.f, 0.f, -0.005f * i);
  }
  return f;
}

inline std::vector<ObjectInfo> ToyObjects(int count, int cloud_points) {
  std::vector<ObjectInfo> objs;
  for (int o = 0; o < count; ++o) {
    ObjectInfo info;
    info.id = "toy_" + std::to_string(o);
    info.cloud = ToyCloud(cloud_points, 0.1f * o);
    info.part_in_object_closed = Eigen::Isometry3f::Identity();
    info.part_in_object_closed.translation() = Eigen::Vector3f(0.f, -0.15f, 0.f);
    info.task_index = o % 4;
    objs.push_back(info);
  }
  return objs;
}

struct ToyEnv {
  int object = 0;
  int t = 0;
  int episode_len = 12;
  float q = 0.f;
  Eigen::Vector3f hand{0.06f, 0.22f, 0.2f};
  Eigen::Vector3f handle() const { return Eigen::Vector3f(0.f, 0.25f * std::cos(q), 0.2f) ; }

  EnvState State() const {
    EnvState s;
    s.object.position = Eigen::Vector3f(0.f, 0.15f, 0.f);
    s.part.position = Eigen::Vector3f(0.f, 0.f, 0.f);
    s.part.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(q, Eigen::Vector3f::UnitZ()));
    s.finger1.position = hand + Eigen::Vector3f(0.f, 0.02f, 0.f);
    s.finger2.position = hand - Eigen::Vector3f(0.f, 0.02f, 0.f);
    s.root_position = Eigen::Vector3f(0.6f, 0.f, 0.5f);
    s.hand_tip = hand;
    for (int d = 0; d < 43; ++d) s.state[d] = 0.f;
    s.state[0] = hand.x(); s.state[1] = hand.y(); s.state[2] = hand.z(); s.state[18] = q;
    s.state[19] = static_cast<float>(t) / episode_len;
    return s;
  }

  // Applies an action; fills the outcome part of `step` and resets on done.
  void Step(const std::array<float, 11>& a, EnvStep* step) {
    hand += 0.05f * Eigen::Vector3f(a[0], a[1], a[2]);
    const Eigen::Vector3f h = handle();
    const float d = (hand - h).norm();
    step->contacts_in_part.clear();
    if (d < 0.08f) {
      q = std::min(1.f, q + 0.05f);
      const Eigen::Quaternionf r(Eigen::AngleAxisf(q, Eigen::Vector3f::UnitZ()));
      step->contacts_in_part.push_back(r.conjugate() * hand);
    }
    step->task_reward = -d + q;
    ++t;
    step->done = t >= episode_len;
    step->timeout = step->done;
    step->success = q > 0.09f;
    step->has_terminal = step->done;
    if (step->done) step->terminal = State();
    if (step->done) {
      t = 0; q = 0.f; hand = Eigen::Vector3f(0.06f, 0.22f, 0.2f);
    }
    step->now = State();
  }
};

// A small configuration for fast tests.
inline LearnerConfig TinyConfig() {
  LearnerConfig c;
  c.threads = 1;
  c.observation.object_points = 128;
  c.observation.finger_points = 8;
  c.contact_predictor.sa = {{64, 0.2f, 16, {16, 16}}, {16, 0.4f, 8, {32}}};
  c.contact_predictor.fp = {{32}, {16}};
  c.contact_predictor.head_width = 16;
  c.actor_critic.point_mlp = {32, 32};
  c.actor_critic.pool_max_channels = 16;
  c.actor_critic.global_mlp = {32, 16};
  c.actor_critic.head_mlp = {32, 32};
  c.ppo.horizon = 4;
  c.ppo.minibatches = 2;
  c.ppo.epochs = 2;
  c.cp_training.minibatch_objects = 2;
  c.cp_training.epochs = 1;
  c.cp_training.success_gate = 0.f;
  return c;
}

}  // namespace e2eaff::learner::testing
