#include "learner/point_ops.h"

#include "learner/point_index.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace e2eaff::learner {
namespace {

constexpr double kIdwEps = 1e-8;

// Runs body(b, lo, hi) over [lo, hi) slices of each batch element's rows,
// cut where at::parallel_for's chunks cross a batch boundary.
template <typename Body>
void ForBatchRows(int64_t B, int64_t rows, int64_t grain, const Body& body) {
  at::parallel_for(0, B * rows, grain, [&](int64_t j0, int64_t j1) {
    for (int64_t j = j0; j < j1;) {
      const int64_t b = j / rows, lo = j - b * rows, hi = std::min(rows, lo + (j1 - j));
      body(b, lo, hi);
      j += hi - lo;
    }
  });
}

torch::Tensor CpuFps(const torch::Tensor& xyz_in, int64_t S) {
  torch::Tensor xyz = xyz_in.contiguous();
  const int64_t B = xyz.size(0), N = xyz.size(1);
  torch::Tensor out = torch::empty({B, S}, torch::kLong);
  const float* p = xyz.data_ptr<float>();
  int64_t* o = out.data_ptr<int64_t>();
  at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) point_index::FarthestPoints(p + b * N * 3, N, S, o + b * S);
  });
  return out;
}

torch::Tensor CpuBallQuery(const torch::Tensor& xyz_in, const torch::Tensor& c_in, float radius, int64_t k) {
  torch::Tensor xyz = xyz_in.contiguous(), cen = c_in.contiguous();
  const int64_t B = xyz.size(0), N = xyz.size(1), S = cen.size(1);
  torch::Tensor out = torch::empty({B, S, k}, torch::kLong);
  const float* p = xyz.data_ptr<float>();
  const float* c = cen.data_ptr<float>();
  int64_t* o = out.data_ptr<int64_t>();
  const float r2 = radius * radius;
  ForBatchRows(B, S, 64, [&](int64_t b, int64_t lo, int64_t hi) {
    point_index::BallQuery(p + b * N * 3, N, c + (b * S + lo) * 3, hi - lo, r2, k, o + (b * S + lo) * k);
  });
  return out;
}

std::pair<torch::Tensor, torch::Tensor> CpuThreeNN(const torch::Tensor& d_in, const torch::Tensor& s_in) {
  torch::Tensor dense = d_in.contiguous(), sparse = s_in.contiguous();
  const int64_t B = dense.size(0), N = dense.size(1), S = sparse.size(1);
  const int64_t m = std::min<int64_t>(3, S);
  torch::Tensor idx = torch::empty({B, N, m}, torch::kLong);
  torch::Tensor w = torch::empty({B, N, m}, torch::kFloat);
  const float* dp = dense.data_ptr<float>();
  const float* sp = sparse.data_ptr<float>();
  int64_t* io = idx.data_ptr<int64_t>();
  float* wo = w.data_ptr<float>();
  ForBatchRows(B, N, 256, [&](int64_t b, int64_t lo, int64_t hi) {
    const int64_t j0 = b * N + lo;
    std::vector<float> d2((hi - lo) * m);
    point_index::NearestThree(sp + b * S * 3, S, dp + j0 * 3, hi - lo, io + j0 * m, d2.data());
    for (int64_t r = 0; r < hi - lo; ++r) {
      double wr[3], sum = 0;
      for (int64_t t = 0; t < m; ++t) {
        wr[t] = 1.0 / (std::sqrt(static_cast<double>(d2[r * m + t])) + kIdwEps);
        sum += wr[t];
      }
      for (int64_t t = 0; t < m; ++t) wo[(j0 + r) * m + t] = static_cast<float>(wr[t] / sum);
    }
  });
  return {idx, w};
}

}  // namespace

torch::Tensor FarthestPointSampleTensor(const torch::Tensor& xyz, int64_t S) {
  torch::NoGradGuard ng;
  const int64_t B = xyz.size(0), N = xyz.size(1);
  auto opts_l = torch::TensorOptions().dtype(torch::kLong).device(xyz.device());
  torch::Tensor out = torch::empty({B, S}, opts_l);
  torch::Tensor dist = torch::full({B, N}, std::numeric_limits<float>::max(), xyz.options());
  torch::Tensor far = torch::zeros({B}, opts_l);
  torch::Tensor bidx = torch::arange(B, opts_l);
  for (int64_t s = 0; s < S; ++s) {
    out.select(1, s).copy_(far);
    torch::Tensor c = xyz.index({bidx, far}).unsqueeze(1);  // [B,1,3]
    torch::Tensor d = (xyz - c).pow(2).sum(-1);
    dist = torch::minimum(dist, d);
    far = std::get<1>(dist.max(1));  // first maximal index
  }
  return out;
}

torch::Tensor BallQueryTensor(const torch::Tensor& xyz, const torch::Tensor& centres, float radius, int64_t k) {
  torch::NoGradGuard ng;
  const int64_t N = xyz.size(1);
  torch::Tensor d = (centres.unsqueeze(2) - xyz.unsqueeze(1)).pow(2).sum(-1);  // [B,S,N]
  torch::Tensor within = d < radius * radius;
  auto opts_l = torch::TensorOptions().dtype(torch::kLong).device(xyz.device());
  torch::Tensor ar = torch::arange(N, opts_l).expand_as(d);
  torch::Tensor key = torch::where(within, ar, torch::full_like(ar, N));
  torch::Tensor sorted = std::get<0>(key.sort(-1));
  int64_t kk = std::min<int64_t>(k, N);
  torch::Tensor first = sorted.narrow(-1, 0, kk);
  if (kk < k) first = torch::cat({first, torch::full({first.size(0), first.size(1), k - kk}, N, opts_l)}, -1);
  torch::Tensor head = first.select(-1, 0).unsqueeze(-1);
  head = torch::where(head == N, torch::zeros_like(head), head);
  return torch::where(first == N, head.expand_as(first), first);
}

std::pair<torch::Tensor, torch::Tensor> ThreeNNTensor(const torch::Tensor& dense, const torch::Tensor& sparse) {
  torch::NoGradGuard ng;
  const int64_t m = std::min<int64_t>(3, sparse.size(1));
  torch::Tensor d = (dense.unsqueeze(2) - sparse.unsqueeze(1)).pow(2).sum(-1);  // [B,N,S]
  // Stable ascending sort gives lower indices first on ties.
  auto sorted = d.sort(/*stable=*/true, -1, false);
  torch::Tensor dist = std::get<0>(sorted).narrow(-1, 0, m);
  torch::Tensor idx = std::get<1>(sorted).narrow(-1, 0, m);
  torch::Tensor w = 1.0 / (dist.to(torch::kDouble).sqrt() + kIdwEps);
  w = (w / w.sum(-1, true)).to(torch::kFloat);
  return {idx.contiguous(), w.contiguous()};
}

torch::Tensor FarthestPointSample(const torch::Tensor& xyz, int64_t npoint) {
  TORCH_CHECK(xyz.dim() == 3 && xyz.size(2) == 3, "FarthestPointSample: xyz must be [B,N,3]");
  TORCH_CHECK(npoint >= 1 && npoint <= xyz.size(1), "FarthestPointSample: npoint must be in [1, N]");
  if (xyz.device().is_cpu()) return CpuFps(xyz.detach().to(torch::kFloat), npoint);
  return FarthestPointSampleTensor(xyz.detach(), npoint);
}

torch::Tensor BallQuery(const torch::Tensor& xyz, const torch::Tensor& centres, float radius, int64_t k) {
  TORCH_CHECK(xyz.dim() == 3 && centres.dim() == 3, "BallQuery: inputs must be [B,N,3] and [B,S,3]");
  if (xyz.device().is_cpu()) return CpuBallQuery(xyz.detach(), centres.detach(), radius, k);
  return BallQueryTensor(xyz.detach(), centres.detach(), radius, k);
}

std::pair<torch::Tensor, torch::Tensor> ThreeNN(const torch::Tensor& dense, const torch::Tensor& sparse) {
  TORCH_CHECK(dense.dim() == 3 && sparse.dim() == 3 && sparse.size(1) >= 1, "ThreeNN: bad shapes");
  if (dense.device().is_cpu()) return CpuThreeNN(dense.detach(), sparse.detach());
  return ThreeNNTensor(dense.detach(), sparse.detach());
}

torch::Tensor Gather(const torch::Tensor& points, const torch::Tensor& idx) {
  const int64_t B = points.size(0), N = points.size(1), C = points.size(2);
  torch::Tensor flat = idx.reshape({B, -1});
  torch::Tensor offs = torch::arange(B, flat.options()).mul_(N).unsqueeze(1);
  torch::Tensor g = points.reshape({B * N, C}).index_select(0, (flat + offs).reshape({-1}));
  std::vector<int64_t> shape(idx.sizes().begin(), idx.sizes().end());
  shape.push_back(C);
  return g.view(shape);
}

torch::Tensor Interpolate(const torch::Tensor& sparse_feats, const torch::Tensor& idx, const torch::Tensor& weight) {
  torch::Tensor g = Gather(sparse_feats, idx);  // [B,N,m,C]
  return (g * weight.unsqueeze(-1)).sum(2);
}

torch::Tensor MaxMeanPoolTensor(const torch::Tensor& h, int64_t cm) {
  const int64_t C = h.size(2);
  std::vector<torch::Tensor> pooled;
  if (cm > 0) pooled.push_back(std::get<0>(h.narrow(2, 0, cm).max(1)));
  if (cm < C) pooled.push_back(h.narrow(2, cm, C - cm).mean(1));
  return pooled.size() == 1 ? pooled[0] : torch::cat(pooled, -1);
}

namespace {

// out[b] = (max over points of channels [0, cm), mean of [cm, C)); arg (when
// given) = the first point holding each maximum. Written as plain loops over
// contiguous rows so the compiler vectorises the max and the sum; the argmax
// is a second pass that stops at the first match.
void PoolRows(const float* hp, int64_t B, int64_t P, int64_t C, int64_t cm, float* op, int64_t* ap) {
  at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      const float* row = hp + b * P * C;
      float* o = op + b * C;
      std::copy(row, row + C, o);
      for (int64_t p = 1; p < P; ++p) {
        const float* r = row + p * C;
        for (int64_t c = 0; c < cm; ++c) o[c] = std::max(o[c], r[c]);
        for (int64_t c = cm; c < C; ++c) o[c] += r[c];
      }
      const float inv_p = 1.f / static_cast<float>(P);
      for (int64_t c = cm; c < C; ++c) o[c] *= inv_p;
      if (ap == nullptr) continue;
      int64_t* a = ap + b * std::max<int64_t>(cm, 1);
      for (int64_t c = 0; c < cm; ++c) {
        int64_t p = 0;
        while (p + 1 < P && row[p * C + c] != o[c]) ++p;
        a[c] = p;
      }
    }
  });
}

// The pooling as one autograd node over contiguous [B,P,C] rows: forward
// keeps the argmax of each max channel; backward writes each point's row of
// the input gradient once (the mean share everywhere, the max gradient at
// its argmax).
class MaxMeanPoolFunction : public torch::autograd::Function<MaxMeanPoolFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& h_in, int64_t cm) {
    const torch::Tensor h = h_in.contiguous();
    const int64_t B = h.size(0), P = h.size(1), C = h.size(2);
    torch::Tensor out = torch::empty({B, C}, h.options());
    torch::Tensor arg = torch::empty({B, std::max<int64_t>(cm, 1)}, h.options().dtype(torch::kLong));
    PoolRows(h.data_ptr<float>(), B, P, C, cm, out.data_ptr<float>(), arg.data_ptr<int64_t>());
    ctx->save_for_backward({arg});
    ctx->saved_data["P"] = P;
    ctx->saved_data["cm"] = cm;
    return out;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const torch::Tensor arg = ctx->get_saved_variables()[0];
    const int64_t P = ctx->saved_data["P"].toInt(), cm = ctx->saved_data["cm"].toInt();
    const torch::Tensor g = grads[0].contiguous();
    const int64_t B = g.size(0), C = g.size(1);
    torch::Tensor dh = torch::empty({B, P, C}, g.options());
    const float* gp = g.data_ptr<float>();
    const int64_t* ap = arg.data_ptr<int64_t>();
    float* dp = dh.data_ptr<float>();
    const float inv_p = 1.f / static_cast<float>(P);
    at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
      for (int64_t b = b0; b < b1; ++b) {
        const float* gb = gp + b * C;
        const int64_t* a = ap + b * std::max<int64_t>(cm, 1);
        float* db = dp + b * P * C;
        for (int64_t p = 0; p < P; ++p) {
          float* r = db + p * C;
          for (int64_t c = 0; c < cm; ++c) r[c] = 0.f;
          for (int64_t c = cm; c < C; ++c) r[c] = gb[c] * inv_p;
        }
        for (int64_t c = 0; c < cm; ++c) db[a[c] * C + c] = gb[c];
      }
    });
    return {dh, torch::Tensor()};
  }
};

}  // namespace

torch::Tensor MaxMeanPool(const torch::Tensor& h, int64_t cm) {
  TORCH_CHECK(h.dim() == 3 && cm >= 0 && cm <= h.size(2), "MaxMeanPool: h must be [B,P,C] with 0 <= cm <= C");
  if (!h.device().is_cpu() || h.scalar_type() != torch::kFloat || h.size(1) == 0) return MaxMeanPoolTensor(h, cm);
  if (!h.requires_grad() || !torch::GradMode::is_enabled()) {  // acting: no argmax, no graph
    const torch::Tensor hc = h.contiguous();
    torch::Tensor out = torch::empty({h.size(0), h.size(2)}, h.options());
    PoolRows(hc.data_ptr<float>(), h.size(0), h.size(1), h.size(2), cm, out.data_ptr<float>(), nullptr);
    return out;
  }
  return MaxMeanPoolFunction::apply(h, cm);
}

}  // namespace e2eaff::learner
