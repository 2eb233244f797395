#include "learner/contact_buffer.h"

#include <algorithm>

namespace e2eaff::learner {

void ContactBuffer::Add(const ContactRecord& r, const std::string& eviction, std::mt19937_64& rng) {
  if (static_cast<int>(records_.size()) < capacity_) {
    records_.push_back(r);
    return;
  }
  size_t victim = 0;
  if (eviction == "lowest_reward" || eviction == "highest_reward") {
    const bool low = eviction == "lowest_reward";
    for (size_t i = 1; i < records_.size(); ++i)
      if (low ? records_[i].reward < records_[victim].reward : records_[i].reward > records_[victim].reward)
        victim = i;
  } else {
    victim = static_cast<size_t>(rng() % static_cast<uint64_t>(records_.size()));
  }
  records_[victim] = r;
}

std::vector<int32_t> ContactCounts(const PreparedObject& object, const ContactBuffer& buffer, float radius) {
  const float r2 = radius * radius;
  std::vector<int32_t> counts(object.points.size(), 0);
  const auto& recs = buffer.records();
  for (size_t i = 0; i < object.points.size(); ++i) {
    if (!object.on_target[i]) continue;
    const Eigen::Vector3f& p = object.points[i];
    int32_t c = 0;
    for (const auto& q : recs) {
      const float dx = p.x() - q.position_in_part.x(), dy = p.y() - q.position_in_part.y(),
                  dz = p.z() - q.position_in_part.z();
      if (dx * dx + dy * dy + dz * dz < r2) ++c;
    }
    counts[i] = c;
  }
  return counts;
}

std::vector<std::vector<float>> DynamicGroundTruth(const ContactBufferConfig& config,
                                                   const std::vector<PreparedObject>& objects,
                                                   const std::vector<ContactBuffer>& buffers) {
  std::vector<std::vector<int32_t>> counts;
  int32_t global_max = 0;
  for (size_t o = 0; o < objects.size(); ++o) {
    counts.push_back(ContactCounts(objects[o], buffers[o], config.gt_radius));
    for (int32_t c : counts.back()) global_max = std::max(global_max, c);
  }
  std::vector<std::vector<float>> gt(objects.size());
  for (size_t o = 0; o < objects.size(); ++o) {
    int32_t mx = global_max;
    if (config.gt_normalization == "per_object") mx = *std::max_element(counts[o].begin(), counts[o].end());
    const double denom = static_cast<double>(mx) + config.gt_eps;
    gt[o].resize(counts[o].size());
    for (size_t i = 0; i < counts[o].size(); ++i)
      gt[o][i] = denom > 0 ? static_cast<float>(counts[o][i] / denom) * objects[o].mask_f[i] : 0.f;
  }
  return gt;
}

}  // namespace e2eaff::learner
