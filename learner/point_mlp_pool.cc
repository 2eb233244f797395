#include "learner/point_mlp_pool.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cstdint>

#include "platform/vector_clones.h"

namespace e2eaff::learner {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

// The pooling loops get AVX2 and AVX-512 clones (platform/vector_clones.h).

// rows[r][c] = max(rows[r][c] + bias[c], 0) for r in [0, n).
E2EAFF_VECTOR_CLONES void BiasRelu(float* rows, const float* bias, int64_t n, int64_t C) {
  for (int64_t r = 0; r < n; ++r) {
    float* z = rows + r * C;
    for (int64_t c = 0; c < C; ++c) z[c] = std::max(z[c] + bias[c], 0.f);
  }
}

// Last layer: bias + ReLU on one sample's P rows, then its pooled row. For
// the backward pass (arg and mask given): each max channel's first point
// holding the max, or -1 where the max is 0 (the ReLU passes no gradient),
// and the mean channels' ReLU mask, [P, C - cm] bytes — all the backward
// pass needs of the layer, so its rows need not be kept.
E2EAFF_VECTOR_CLONES void BiasReluPool(float* rows, const float* bias, int64_t P, int64_t C, int64_t cm, float* out,
                                       int64_t* arg, uint8_t* mask) {
  BiasRelu(rows, bias, P, C);
  std::copy(rows, rows + C, out);
  for (int64_t p = 1; p < P; ++p) {
    const float* r = rows + p * C;
    for (int64_t c = 0; c < cm; ++c) out[c] = std::max(out[c], r[c]);
    for (int64_t c = cm; c < C; ++c) out[c] += r[c];
  }
  const float inv_p = 1.f / static_cast<float>(P);
  for (int64_t c = cm; c < C; ++c) out[c] *= inv_p;
  if (arg == nullptr) return;
  for (int64_t c = 0; c < cm; ++c) {
    int64_t p = 0;
    while (p + 1 < P && rows[p * C + c] != out[c]) ++p;
    arg[c] = out[c] > 0.f ? p : -1;
  }
  const int64_t Cm = C - cm;
  for (int64_t p = 0; p < P; ++p) {
    const float* __restrict r = rows + p * C + cm;
    uint8_t* __restrict m = mask + p * Cm;
    for (int64_t c = 0; c < Cm; ++c) m[c] = r[c] > 0.f;
  }
}

// One sample's dz of the last layer (P rows): the pooling's gradient g
// through the ReLU (BiasReluPool's arg and mask); its bias gradient added to db.
E2EAFF_VECTOR_CLONES void PoolReluBackward(const float* g, const uint8_t* mask, const int64_t* arg, int64_t P,
                                           int64_t C, int64_t cm, float* dz, float* db) {
  const float inv_p = 1.f / static_cast<float>(P);
  const int64_t Cm = C - cm;
  // __restrict, and the mask as a factor rather than a branch: with either
  // missing the compiler keeps this loop scalar (a byte pointer may alias
  // anything). Upstream gradients are finite here (a non-finite one makes
  // the update skip its step), so 0 x g is 0.
  const float* __restrict g_mean = g + cm;
  float* __restrict db_mean = db + cm;
  for (int64_t p = 0; p < P; ++p) {
    const uint8_t* __restrict m = mask + p * Cm;
    float* __restrict d = dz + p * C;
    for (int64_t c = 0; c < cm; ++c) d[c] = 0.f;
    for (int64_t c = 0; c < Cm; ++c) {
      const float v = g_mean[c] * inv_p * static_cast<float>(m[c]);  // m is 0 or 1
      d[cm + c] = v;
      db_mean[c] += v;
    }
  }
  for (int64_t c = 0; c < cm; ++c) {
    const int64_t row = arg[c];
    if (row >= 0) {
      dz[row * C + c] = g[c];
      db[c] += g[c];
    }
  }
}

// One sample's rows (P): dh *= (h > 0) in place, its column sums added to db.
E2EAFF_VECTOR_CLONES void ReluBackward(const float* h, int64_t P, int64_t C, float* dh, float* db) {
  for (int64_t p = 0; p < P; ++p) {
    const float* hr = h + p * C;
    float* d = dh + p * C;
    for (int64_t c = 0; c < C; ++c) {
      d[c] = hr[c] > 0.f ? d[c] : 0.f;
      db[c] += d[c];
    }
  }
}

// Samples per chunk: the GEMMs and passes run chunk by chunk, so that one
// chunk's rows of every layer stay in cache between the GEMM and its pass
// (forward) and between the passes and the GEMMs that read them (backward).
int64_t ChunkSamples(int64_t P, int64_t chunk_rows) { return std::max<int64_t>(1, chunk_rows / P); }

// The forward pass; with `acts` it fills h_1..h_L ([B*P, C_i] each, kept for
// the backward pass) and the argmax, else it computes each chunk in scratch
// rows that the next chunk reuses.
torch::Tensor Forward(const torch::Tensor& x, const std::vector<torch::Tensor>& weights,
                      const std::vector<torch::Tensor>& biases, int64_t cm, int64_t chunk_rows,
                      std::vector<torch::Tensor>* acts, torch::Tensor* arg, torch::Tensor* mask) {
  const int64_t B = x.size(0), P = x.size(1), R = B * P;
  const torch::Tensor x_rows = x.reshape({R, x.size(2)});
  const size_t L = weights.size();
  const int64_t chunk = ChunkSamples(P, chunk_rows);
  const int64_t CL = weights.back().size(0);
  torch::Tensor out = torch::empty({B, CL}, x.options());
  float* op = out.data_ptr<float>();
  const int64_t a_stride = std::max<int64_t>(cm, 1);
  if (arg != nullptr) *arg = torch::empty({B, a_stride}, x.options().dtype(torch::kLong));
  int64_t* ap = arg != nullptr ? arg->data_ptr<int64_t>() : nullptr;
  if (mask != nullptr) *mask = torch::empty({R, CL - cm}, x.options().dtype(torch::kUInt8));
  uint8_t* mp = mask != nullptr ? mask->data_ptr<uint8_t>() : nullptr;
  // W_i^T; each layer's rows: all of them (kept for the backward pass, but
  // for the last layer's), or one chunk's.
  std::vector<torch::Tensor> wt, rows(L);
  for (size_t i = 0; i < L; ++i) {
    wt.push_back(weights[i].t());
    const bool keep = acts != nullptr && i + 1 < L;
    rows[i] = torch::empty({keep ? R : std::min(B, chunk) * P, weights[i].size(0)}, x.options());
  }
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    const int64_t nb = std::min(chunk, B - b0), rn = nb * P;
    torch::Tensor h = x_rows.narrow(0, b0 * P, rn);
    for (size_t i = 0; i < L; ++i) {
      const int64_t r0 = acts != nullptr && i + 1 < L ? b0 * P : 0;  // the chunk's first row in rows[i]
      torch::Tensor z = rows[i].narrow(0, r0, rn);
      at::mm_out(z, h, wt[i]);
      const int64_t C = z.size(1);
      float* zp = z.data_ptr<float>();
      const float* bp = biases[i].data_ptr<float>();
      const int64_t b_stride = biases[i].dim() == 2 ? C : 0;  // per-sample bias rows, or one shared row
      if (i + 1 < L) {
        at::parallel_for(0, nb, 1, [&](int64_t s0, int64_t s1) {
          if (b_stride == 0) return BiasRelu(zp + s0 * P * C, bp, (s1 - s0) * P, C);
          for (int64_t s = s0; s < s1; ++s) BiasRelu(zp + s * P * C, bp + (b0 + s) * b_stride, P, C);
        });
      } else {
        at::parallel_for(0, nb, 1, [&](int64_t s0, int64_t s1) {
          for (int64_t s = s0; s < s1; ++s) {
            const int64_t b = b0 + s;
            BiasReluPool(zp + s * P * C, bp + b * b_stride, P, C, cm, op + b * C,
                         ap != nullptr ? ap + b * a_stride : nullptr, mp != nullptr ? mp + b * P * (C - cm) : nullptr);
          }
        });
      }
      h = z;
    }
  }
  if (acts != nullptr) *acts = std::vector<torch::Tensor>(rows.begin(), rows.end() - 1);
  return out;
}

class PointMlpMaxMeanPoolFunction : public torch::autograd::Function<PointMlpMaxMeanPoolFunction> {
 public:
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, torch::TensorList weights,
                               torch::TensorList biases, int64_t cm, int64_t chunk_rows) {
    const std::vector<torch::Tensor> w(weights.begin(), weights.end()), b(biases.begin(), biases.end());
    std::vector<torch::Tensor> acts;
    torch::Tensor arg, mask;
    torch::Tensor out = Forward(x, w, b, cm, chunk_rows, &acts, &arg, &mask);
    std::vector<torch::Tensor> saved = {x, arg, mask};
    saved.insert(saved.end(), w.begin(), w.end());
    saved.insert(saved.end(), acts.begin(), acts.end());
    ctx->save_for_backward(saved);
    ctx->saved_data["L"] = static_cast<int64_t>(w.size());
    ctx->saved_data["cm"] = cm;
    ctx->saved_data["chunk_rows"] = chunk_rows;
    ctx->saved_data["x_grad"] = x.requires_grad();
    c10::List<bool> per_sample_bias;
    for (const torch::Tensor& t : b) per_sample_bias.push_back(t.dim() == 2);
    ctx->saved_data["per_sample_bias"] = per_sample_bias;
    return out;
  }

  // Chunk by chunk: the chunk's dz of the last layer from the pooling's
  // gradient, then per layer (last first) its weight gradient accumulated
  // (dW_i += dz_i^T h_{i-1}, chunks in order), dh = dz_i W_i and the ReLU
  // mask in scratch rows of one chunk. Bias gradients: per sample, summed over
  // the samples in order at the end (or kept per sample for a bias per sample).
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const std::vector<torch::Tensor> s = ctx->get_saved_variables();
    const int64_t L = ctx->saved_data["L"].toInt(), cm = ctx->saved_data["cm"].toInt();
    const int64_t chunk_rows = ctx->saved_data["chunk_rows"].toInt();
    const bool x_grad = ctx->saved_data["x_grad"].toBool();
    const torch::Tensor& x = s[0];
    const torch::Tensor& arg = s[1];
    const torch::Tensor& mask = s[2];
    auto weight = [&](int64_t i) -> const torch::Tensor& { return s[3 + i]; };
    auto act = [&](int64_t i) -> const torch::Tensor& { return s[3 + L + i]; };  // h_{i+1}, i < L - 1
    const int64_t B = x.size(0), P = x.size(1), R = B * P, Cin = x.size(2);
    const torch::Tensor x_rows = x.reshape({R, Cin});
    const torch::Tensor g = grads[0].contiguous();
    const int64_t CL = g.size(1);
    const int64_t chunk = ChunkSamples(P, chunk_rows), chunk_r = std::min(B, chunk) * P;
    const torch::TensorOptions f = g.options();
    tensor_list dw(L), db_part(L), scratch(L);  // scratch[i]: one chunk's dz of layer i
    for (int64_t i = 0; i < L; ++i) {
      dw[i] = torch::zeros(weight(i).sizes(), f);
      db_part[i] = torch::zeros({B, weight(i).size(0)}, f);
      scratch[i] = torch::empty({chunk_r, weight(i).size(0)}, f);
    }
    torch::Tensor dx = x_grad ? torch::empty({R, Cin}, f) : torch::Tensor();
    const int64_t a_stride = std::max<int64_t>(cm, 1);
    for (int64_t b0 = 0; b0 < B; b0 += chunk) {
      const int64_t nb = std::min(chunk, B - b0), r0 = b0 * P, rn = nb * P;
      torch::Tensor dz = scratch[L - 1].narrow(0, 0, rn);
      {
        const float* gp = g.data_ptr<float>() + b0 * CL;
        const uint8_t* mp = mask.data_ptr<uint8_t>() + r0 * (CL - cm);
        const int64_t* ap = arg.data_ptr<int64_t>() + b0 * a_stride;
        float* dp = dz.data_ptr<float>();
        float* dbp = db_part[L - 1].data_ptr<float>() + b0 * CL;
        at::parallel_for(0, nb, 1, [&](int64_t s0, int64_t s1) {
          for (int64_t b = s0; b < s1; ++b)
            PoolReluBackward(gp + b * CL, mp + b * P * (CL - cm), ap + b * a_stride, P, CL, cm, dp + b * P * CL,
                             dbp + b * CL);
        });
      }
      for (int64_t i = L - 1; i >= 0; --i) {
        const torch::Tensor h_prev = (i > 0 ? act(i - 1) : x_rows).narrow(0, r0, rn);
        dw[i].addmm_(dz.t(), h_prev);
        if (i == 0) {
          if (x_grad) {
            torch::Tensor dx_rows = dx.narrow(0, r0, rn);
            at::mm_out(dx_rows, dz, weight(0));
          }
          break;
        }
        // Through h_i's ReLU: dz_{i-1} = (dz_i W_i) * (h_i > 0), and its bias gradient.
        torch::Tensor dh = scratch[i - 1].narrow(0, 0, rn);
        at::mm_out(dh, dz, weight(i));
        const int64_t C = dh.size(1);
        float* dp = dh.data_ptr<float>();
        const float* hp = h_prev.data_ptr<float>();
        float* dbp = db_part[i - 1].data_ptr<float>() + b0 * C;
        at::parallel_for(0, nb, 1, [&](int64_t s0, int64_t s1) {
          for (int64_t b = s0; b < s1; ++b) ReluBackward(hp + b * P * C, P, C, dp + b * P * C, dbp + b * C);
        });
        dz = dh;
      }
    }
    tensor_list out = {x_grad ? dx.view(x.sizes()) : torch::Tensor()};
    out.insert(out.end(), dw.begin(), dw.end());
    const std::vector<bool> per_sample_bias = ctx->saved_data["per_sample_bias"].toBoolList().vec();
    for (int64_t i = 0; i < L; ++i) out.push_back(per_sample_bias[i] ? db_part[i] : db_part[i].sum(0));
    out.push_back(torch::Tensor());  // cm
    out.push_back(torch::Tensor());  // chunk_rows
    return out;
  }
};

}  // namespace

torch::Tensor PointMlpMaxMeanPool(const torch::Tensor& x_in, const std::vector<torch::Tensor>& weights,
                                  const std::vector<torch::Tensor>& biases, int64_t cm, int64_t chunk_rows) {
  TORCH_CHECK(x_in.dim() == 3 && x_in.size(1) >= 1 && x_in.is_cpu() && x_in.scalar_type() == torch::kFloat,
              "PointMlpMaxMeanPool: x must be a CPU float [B,P,C] with P >= 1");
  TORCH_CHECK(!weights.empty() && weights.size() == biases.size(), "PointMlpMaxMeanPool: one bias per weight");
  int64_t c = x_in.size(2);
  for (size_t i = 0; i < weights.size(); ++i) {
    const bool bias_ok = (biases[i].dim() == 1 && biases[i].size(0) == weights[i].size(0)) ||
                         (biases[i].dim() == 2 && biases[i].size(0) == x_in.size(0) &&
                          biases[i].size(1) == weights[i].size(0));
    TORCH_CHECK(weights[i].dim() == 2 && weights[i].size(1) == c && bias_ok && weights[i].is_cpu() && biases[i].is_cpu() &&
                    weights[i].scalar_type() == torch::kFloat && biases[i].scalar_type() == torch::kFloat,
                "PointMlpMaxMeanPool: layer ", i, " has mismatched shapes or is not CPU float");
    c = weights[i].size(0);
  }
  TORCH_CHECK(cm >= 0 && cm <= c, "PointMlpMaxMeanPool: need 0 <= max_channels <= ", c);
  TORCH_CHECK(chunk_rows >= 1, "PointMlpMaxMeanPool: need chunk_rows >= 1");
  const torch::Tensor x = x_in.contiguous();
  std::vector<torch::Tensor> b;
  for (const torch::Tensor& t : biases) b.push_back(t.contiguous());
  bool needs_grad = x.requires_grad();
  for (size_t i = 0; i < weights.size(); ++i) needs_grad |= weights[i].requires_grad() || b[i].requires_grad();
  if (!needs_grad || !torch::GradMode::is_enabled()) {
    torch::NoGradGuard ng;
    return Forward(x, weights, b, cm, chunk_rows, nullptr, nullptr, nullptr);
  }
  // As TensorLists, so that autograd sees every weight and bias as an input.
  return PointMlpMaxMeanPoolFunction::apply(x, torch::TensorList(weights), torch::TensorList(b), cm, chunk_rows);
}

}  // namespace e2eaff::learner
