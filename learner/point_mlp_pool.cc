#include "learner/point_mlp_pool.h"

#include <ATen/Parallel.h>

#include <algorithm>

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

// Last layer: bias + ReLU on one sample's P rows, then its pooled row (and,
// when arg is given, the first point holding each max).
E2EAFF_VECTOR_CLONES void BiasReluPool(float* rows, const float* bias, int64_t P, int64_t C, int64_t cm, float* out, int64_t* arg) {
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
    arg[c] = p;
  }
}

// One sample's dz of the last layer (P rows): the pooling's gradient g
// through the ReLU of h; its bias gradient added to db.
E2EAFF_VECTOR_CLONES void PoolReluBackward(const float* g, const float* h, const int64_t* arg, int64_t P, int64_t C,
                                           int64_t cm, float* dz, float* db) {
  const float inv_p = 1.f / static_cast<float>(P);
  for (int64_t p = 0; p < P; ++p) {
    const float* hr = h + p * C;
    float* d = dz + p * C;
    for (int64_t c = 0; c < cm; ++c) d[c] = 0.f;
    for (int64_t c = cm; c < C; ++c) {
      d[c] = hr[c] > 0.f ? g[c] * inv_p : 0.f;
      db[c] += d[c];
    }
  }
  for (int64_t c = 0; c < cm; ++c) {
    const int64_t row = arg[c];
    if (h[row * C + c] > 0.f) {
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

// The forward pass; fills `acts` with h_1..h_L ([B*P, C_i] each) and, when
// arg is defined, the argmax.
torch::Tensor Forward(const torch::Tensor& x, const std::vector<torch::Tensor>& weights,
                      const std::vector<torch::Tensor>& biases, int64_t cm, std::vector<torch::Tensor>* acts,
                      torch::Tensor* arg) {
  const int64_t B = x.size(0), P = x.size(1), R = B * P;
  torch::Tensor h = x.reshape({R, x.size(2)});
  const size_t L = weights.size();
  torch::Tensor out;
  for (size_t i = 0; i < L; ++i) {
    torch::Tensor z = torch::mm(h, weights[i].t());
    const int64_t C = z.size(1);
    float* zp = z.data_ptr<float>();
    const float* bp = biases[i].data_ptr<float>();
    if (i + 1 < L) {
      at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) { BiasRelu(zp + b0 * P * C, bp, (b1 - b0) * P, C); });
    } else {
      out = torch::empty({B, C}, x.options());
      float* op = out.data_ptr<float>();
      const int64_t a_stride = std::max<int64_t>(cm, 1);
      if (arg != nullptr) *arg = torch::empty({B, a_stride}, x.options().dtype(torch::kLong));
      int64_t* ap = arg != nullptr ? arg->data_ptr<int64_t>() : nullptr;
      at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
        for (int64_t b = b0; b < b1; ++b)
          BiasReluPool(zp + b * P * C, bp, P, C, cm, op + b * C, ap != nullptr ? ap + b * a_stride : nullptr);
      });
    }
    if (acts != nullptr) acts->push_back(z);
    h = z;
  }
  return out;
}

class PointMlpMaxMeanPoolFunction : public torch::autograd::Function<PointMlpMaxMeanPoolFunction> {
 public:
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, torch::TensorList weights,
                               torch::TensorList biases, int64_t cm) {
    const std::vector<torch::Tensor> w(weights.begin(), weights.end()), b(biases.begin(), biases.end());
    std::vector<torch::Tensor> acts;
    torch::Tensor arg;
    torch::Tensor out = Forward(x, w, b, cm, &acts, &arg);
    std::vector<torch::Tensor> saved = {x, arg};
    saved.insert(saved.end(), w.begin(), w.end());
    saved.insert(saved.end(), acts.begin(), acts.end());
    ctx->save_for_backward(saved);
    ctx->saved_data["L"] = static_cast<int64_t>(w.size());
    ctx->saved_data["cm"] = cm;
    ctx->saved_data["x_grad"] = x.requires_grad();
    return out;
  }

  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const std::vector<torch::Tensor> s = ctx->get_saved_variables();
    const int64_t L = ctx->saved_data["L"].toInt(), cm = ctx->saved_data["cm"].toInt();
    const torch::Tensor& x = s[0];
    const torch::Tensor& arg = s[1];
    auto weight = [&](int64_t i) -> const torch::Tensor& { return s[2 + i]; };
    auto act = [&](int64_t i) -> const torch::Tensor& { return s[2 + L + i]; };  // h_{i+1}
    const int64_t B = x.size(0), P = x.size(1), R = B * P;
    const torch::Tensor g = grads[0].contiguous();
    const int64_t CL = g.size(1);
    // dz_L: the pooling's gradient through the last ReLU, and db_L per sample.
    torch::Tensor dz = torch::empty({R, CL}, g.options());
    torch::Tensor db_part = torch::zeros({B, CL}, g.options());
    {
      const float* gp = g.data_ptr<float>();
      const float* hp = act(L - 1).data_ptr<float>();
      const int64_t* ap = arg.data_ptr<int64_t>();
      float* dp = dz.data_ptr<float>();
      float* dbp = db_part.data_ptr<float>();
      const int64_t a_stride = std::max<int64_t>(cm, 1);
      at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
        for (int64_t b = b0; b < b1; ++b)
          PoolReluBackward(gp + b * CL, hp + b * P * CL, ap + b * a_stride, P, CL, cm, dp + b * P * CL, dbp + b * CL);
      });
    }
    tensor_list dw(L), dbias(L);
    torch::Tensor dx;
    for (int64_t i = L - 1; i >= 0; --i) {
      dbias[i] = db_part.sum(0);
      const torch::Tensor h_prev = i > 0 ? act(i - 1) : x.reshape({R, x.size(2)});
      dw[i] = torch::mm(dz.t(), h_prev);
      if (i == 0 && !ctx->saved_data["x_grad"].toBool()) break;
      torch::Tensor dh = torch::mm(dz, weight(i));  // [R, C_{i-1}]
      if (i == 0) {
        dx = dh.view(x.sizes());
        break;
      }
      // Through h_i's ReLU: dz_{i-1} = dh * (h > 0), and its bias gradient.
      const int64_t C = dh.size(1);
      db_part = torch::zeros({B, C}, g.options());
      float* dp = dh.data_ptr<float>();
      const float* hp = h_prev.data_ptr<float>();
      float* dbp = db_part.data_ptr<float>();
      at::parallel_for(0, B, 1, [&](int64_t b0, int64_t b1) {
        for (int64_t b = b0; b < b1; ++b) ReluBackward(hp + b * P * C, P, C, dp + b * P * C, dbp + b * C);
      });
      dz = dh;
    }
    tensor_list out = {dx};
    out.insert(out.end(), dw.begin(), dw.end());
    out.insert(out.end(), dbias.begin(), dbias.end());
    out.push_back(torch::Tensor());  // cm
    return out;
  }
};

}  // namespace

torch::Tensor PointMlpMaxMeanPool(const torch::Tensor& x_in, const std::vector<torch::Tensor>& weights,
                                  const std::vector<torch::Tensor>& biases, int64_t cm) {
  TORCH_CHECK(x_in.dim() == 3 && x_in.size(1) >= 1 && x_in.is_cpu() && x_in.scalar_type() == torch::kFloat,
              "PointMlpMaxMeanPool: x must be a CPU float [B,P,C] with P >= 1");
  TORCH_CHECK(!weights.empty() && weights.size() == biases.size(), "PointMlpMaxMeanPool: one bias per weight");
  int64_t c = x_in.size(2);
  for (size_t i = 0; i < weights.size(); ++i) {
    TORCH_CHECK(weights[i].dim() == 2 && weights[i].size(1) == c && biases[i].dim() == 1 &&
                    biases[i].size(0) == weights[i].size(0) && weights[i].is_cpu() && biases[i].is_cpu() &&
                    weights[i].scalar_type() == torch::kFloat && biases[i].scalar_type() == torch::kFloat,
                "PointMlpMaxMeanPool: layer ", i, " has mismatched shapes or is not CPU float");
    c = weights[i].size(0);
  }
  TORCH_CHECK(cm >= 0 && cm <= c, "PointMlpMaxMeanPool: need 0 <= max_channels <= ", c);
  const torch::Tensor x = x_in.contiguous();
  std::vector<torch::Tensor> b;
  for (const torch::Tensor& t : biases) b.push_back(t.contiguous());
  bool needs_grad = x.requires_grad();
  for (size_t i = 0; i < weights.size(); ++i) needs_grad |= weights[i].requires_grad() || b[i].requires_grad();
  if (!needs_grad || !torch::GradMode::is_enabled()) {
    torch::NoGradGuard ng;
    return Forward(x, weights, b, cm, nullptr, nullptr);
  }
  // As TensorLists, so that autograd sees every weight and bias as an input.
  return PointMlpMaxMeanPoolFunction::apply(x, torch::TensorList(weights), torch::TensorList(b), cm);
}

}  // namespace e2eaff::learner
