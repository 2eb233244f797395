#include "learner/rollout_storage.h"

#include <algorithm>

namespace e2eaff::learner {

void SlotRecord::ClearSegment() {
  count = 0;
  waiting = false;
  for (auto* v : {&cloud, &state, &action, &mean, &log_std, &logp, &value, &reward, &done, &scripted, &labelled, &label}) v->clear();
  version.clear();
}

void SlotRecord::KeepLastObservation(int64_t cloud_row, int state_dim) {
  std::vector<float> c(cloud.end() - cloud_row, cloud.end()), s(state.end() - state_dim, state.end());
  ClearSegment();
  cloud = std::move(c);
  state = std::move(s);
}

namespace {

template <typename T>
void CopyRows(const std::vector<T>& from, int64_t first, int64_t rows, int64_t width, std::vector<T>* to,
              int64_t at) {
  std::copy(from.begin() + first * width, from.begin() + (first + rows) * width, to->begin() + at * width);
}

}  // namespace

GatheredRollout GatherRollout(const std::map<int32_t, SlotRecord>& slots, int horizon, int64_t cloud_row,
                              int state_dim, int action_dim) {
  GatheredRollout g;
  for (const auto& [id, s] : slots)
    if (s.recording) g.slot_ids.push_back(id);
  const int64_t E = static_cast<int64_t>(g.slot_ids.size()), H = horizon, M = E * H;
  const int64_t A = action_dim, S = state_dim;
  g.envs = E;
  g.horizon = H;
  g.cloud.resize(M * cloud_row);
  g.state.resize(M * S);
  g.action.resize(M * A);
  g.mean.resize(M * A);
  g.log_std.resize(M * A);
  g.label.resize(M * A);
  for (auto* v : {&g.logp, &g.value, &g.reward, &g.done, &g.scripted, &g.labelled}) v->resize(M);
  g.version.resize(M);
  g.next_cloud.resize(E * cloud_row);
  g.next_state.resize(E * S);
  for (int64_t e = 0; e < E; ++e) {
    const SlotRecord& s = slots.at(g.slot_ids[e]);
    CopyRows(s.cloud, 0, H, cloud_row, &g.cloud, e * H);
    CopyRows(s.cloud, H, 1, cloud_row, &g.next_cloud, e);
    CopyRows(s.state, 0, H, S, &g.state, e * H);
    CopyRows(s.state, H, 1, S, &g.next_state, e);
    CopyRows(s.action, 0, H, A, &g.action, e * H);
    CopyRows(s.mean, 0, H, A, &g.mean, e * H);
    CopyRows(s.log_std, 0, H, A, &g.log_std, e * H);
    CopyRows(s.logp, 0, H, 1, &g.logp, e * H);
    CopyRows(s.value, 0, H, 1, &g.value, e * H);
    CopyRows(s.reward, 0, H, 1, &g.reward, e * H);
    CopyRows(s.done, 0, H, 1, &g.done, e * H);
    if (s.scripted.size() >= static_cast<size_t>(H)) CopyRows(s.scripted, 0, H, 1, &g.scripted, e * H);
    if (s.labelled.size() >= static_cast<size_t>(H) && s.label.size() >= static_cast<size_t>(H * A)) {
      CopyRows(s.labelled, 0, H, 1, &g.labelled, e * H);
      CopyRows(s.label, 0, H, A, &g.label, e * H);
    }
    CopyRows(s.version, 0, H, 1, &g.version, e * H);
  }
  return g;
}

}  // namespace e2eaff::learner
