// Affordance queries: any cloud scored by the acting side's CP.
#include <limits>

#include "absl/strings/str_cat.h"
#include "learner/point_ops.h"
#include "learner/trainer_impl.h"

namespace e2eaff::learner {

// Validates one query and fills its CP input rows (N x 4) and selection.
absl::Status Trainer::Impl::PrepareQuery(const geometry::Points& pts, const std::vector<uint8_t>& mask, float* buf,
                          std::vector<int32_t>* sel) const {
  if (pts.empty()) return absl::InvalidArgumentError("points: empty");
  if (!mask.empty() && mask.size() != pts.size())
    return absl::InvalidArgumentError(
        absl::StrCat("mask: has ", mask.size(), " entries, points has ", pts.size()));
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite()) return absl::InvalidArgumentError(absl::StrCat("points[", i, "]: not finite"));
  const int N = cfg.observation.object_points;
  const int n = static_cast<int>(pts.size());
  sel->clear();
  if (n >= N) {
    *sel = FarthestPointIndices(pts, N);
  } else {
    for (int i = 0; i < N; ++i) sel->push_back(i % n);
  }
  for (int i = 0; i < N; ++i) {
    const auto& p = pts[(*sel)[i]];
    buf[i * 4] = p.x(); buf[i * 4 + 1] = p.y(); buf[i * 4 + 2] = p.z();
    buf[i * 4 + 3] = mask.empty() ? 1.f : (mask[(*sel)[i]] ? 1.f : 0.f);
  }
  return absl::OkStatus();
}

// Maps the N sampled scores back to every input point.
std::vector<float> Trainer::Impl::ScatterScores(const geometry::Points& pts, const std::vector<uint8_t>& mask,
                                 const std::vector<int32_t>& sel, const float* sc) const {
  const int N = cfg.observation.object_points;
  const int n = static_cast<int>(pts.size());
  std::vector<float> scores(n);
  if (n >= N) {
    // Each input point takes the score of its nearest sampled point.
    for (int i = 0; i < n; ++i) {
      float best = std::numeric_limits<float>::max();
      int bi = 0;
      for (int j = 0; j < N; ++j) {
        const float d = (pts[i] - pts[sel[j]]).squaredNorm();
        if (d < best) { best = d; bi = j; }
      }
      scores[i] = sc[bi];
    }
  } else {
    for (int i = 0; i < n; ++i) scores[i] = sc[i];
  }
  if (!mask.empty())
    for (int i = 0; i < n; ++i) scores[i] *= mask[i] ? 1.f : 0.f;
  return scores;
}

std::vector<absl::StatusOr<std::vector<float>>> Trainer::Impl::QueryMaps(const std::vector<MapQuery>& qs) {
  static const std::vector<uint8_t> kNoMask;
  const int N = cfg.observation.object_points;
  std::vector<absl::StatusOr<std::vector<float>>> res(qs.size(), absl::UnknownError("not run"));
  std::vector<std::vector<int32_t>> sels(qs.size());
  std::vector<int> rows;  // query index of each batch row
  std::vector<float> buf;
  std::vector<float> one(static_cast<size_t>(N) * 4);
  for (size_t q = 0; q < qs.size(); ++q) {
    if (qs[q].points == nullptr) {
      res[q] = absl::InvalidArgumentError("points: missing");
      continue;
    }
    const std::vector<uint8_t>& mask = qs[q].mask ? *qs[q].mask : kNoMask;
    absl::Status st = PrepareQuery(*qs[q].points, mask, one.data(), &sels[q]);
    if (!st.ok()) {
      res[q] = st;
      continue;
    }
    buf.insert(buf.end(), one.begin(), one.end());
    rows.push_back(static_cast<int>(q));
  }
  if (rows.empty()) return res;
  torch::Tensor out;
  {
    torch::NoGradGuard ng;
    cp->eval();
    out = cp->forward(FromVec(buf, {static_cast<int64_t>(rows.size()), N, 4}).to(device))
              .to(torch::kCPU)
              .contiguous();
  }
  const float* sc = out.data_ptr<float>();
  for (size_t r = 0; r < rows.size(); ++r) {
    const int q = rows[r];
    const std::vector<uint8_t>& mask = qs[q].mask ? *qs[q].mask : kNoMask;
    res[q] = ScatterScores(*qs[q].points, mask, sels[q], sc + r * N);
  }
  return res;
}

}  // namespace e2eaff::learner
