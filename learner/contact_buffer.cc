#include "learner/contact_buffer.h"

#include <algorithm>

#include "geometry/radius_count.h"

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
  std::vector<int32_t> counts(object.points.size(), 0);
  if (buffer.size() == 0) return counts;
  geometry::Points queries, refs;
  std::vector<size_t> where;
  for (size_t i = 0; i < object.points.size(); ++i)
    if (object.on_target[i]) {
      queries.push_back(object.points[i]);
      where.push_back(i);
    }
  for (const auto& q : buffer.records()) refs.push_back(q.position_in_part);
  auto c = geometry::RadiusCounts(queries, refs, radius);
  if (c.ok()) {
    for (size_t k = 0; k < where.size(); ++k) counts[where[k]] = (*c)[k];
    return counts;
  }
  // Inputs are validated upstream; should the library refuse them anyway,
  // count by brute force with the same (<=) rule.
  const float r2 = radius * radius;
  for (size_t k = 0; k < where.size(); ++k)
    for (const auto& q : refs)
      if ((queries[k] - q).squaredNorm() <= r2) counts[where[k]]++;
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
