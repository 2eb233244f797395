// Contact buffers and the dynamic ground truth (method.md §6, Eq. 1),
// torch-free.
//
// ContactBuffer: at most `capacity` records (position in the target part's
// frame, metres, + the step's reward). Below capacity a record is appended;
// when full it replaces a record chosen by the eviction rule: "random"
// (uniform, the paper), "lowest_reward" or "highest_reward" (the reference's
// rank-based overwrite, as options). The random choice draws from the
// generator passed in, so a run is reproducible.
// DynamicGroundTruth: GT(p) = count(p) / (max count + eps) * mask, count(p) =
// #{q in buffer : |p - q| <= r} (geometry::RadiusCounts; Eq. 1 writes < r,
// which differs only on exact ties), with p the object's prepared points (target
// points in the part frame). Normalisation per object (Eq. 1) or by the
// maximum over all objects ("global", the reference).
// Threading: not synchronised; one caller at a time.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "learner/config.h"
#include "learner/observation.h"

namespace e2eaff::learner {

struct ContactRecord {
  Eigen::Vector3f position_in_part = Eigen::Vector3f::Zero();
  float reward = 0.f;
};

class ContactBuffer {
 public:
  explicit ContactBuffer(int capacity = 512) : capacity_(capacity) {}
  void Add(const ContactRecord& r, const std::string& eviction, std::mt19937_64& rng);
  const std::vector<ContactRecord>& records() const { return records_; }
  std::vector<ContactRecord>& mutable_records() { return records_; }
  int capacity() const { return capacity_; }
  size_t size() const { return records_.size(); }

 private:
  int capacity_;
  std::vector<ContactRecord> records_;
};

// Counts of buffer records within r (<=) of each target point (0 for fixed
// points), via the geometry library's radius grid.
std::vector<int32_t> ContactCounts(const PreparedObject& object, const ContactBuffer& buffer, float radius);

// GT for every object (same order as objects/buffers).
std::vector<std::vector<float>> DynamicGroundTruth(const ContactBufferConfig& config,
                                                   const std::vector<PreparedObject>& objects,
                                                   const std::vector<ContactBuffer>& buffers);

}  // namespace e2eaff::learner
