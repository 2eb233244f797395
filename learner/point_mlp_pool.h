// The actor-critic's per-point backbone and its pooling as one operator
// (internal header: includes torch).
//
// PointMlpMaxMeanPool(x[B,P,Cin], weights, biases, cm) -> [B,C]:
//   h_0 = x, h_i = relu(h_{i-1} W_iᵀ + b_i) (W_i [C_i, C_{i-1}], b_i [C_i], or
//   [B, C_i]: a bias row per sample, e.g. a first layer's term of the
//   sample's centroid; its gradient is then per sample too),
//   out = MaxMeanPool(h_L, cm) (point_ops.h: max over channels [0, cm), mean
//   over the rest; the max's gradient goes to the first point holding it).
// The same values as Linear + relu_ per layer and MaxMeanPool, up to float
// summation order (GEMM kernels chosen by shape, the mean, the bias
// gradients), in one autograd node: per layer one GEMM and one pass that
// adds the bias and applies the ReLU in place (the last pass also pools,
// sample by sample while its rows are in cache); backward per layer one pass
// for the ReLU mask and the bias gradient, and the GEMMs. The module ops make
// about twice the passes over [B*P, C] and a node per op. Saved for the
// backward pass: h_1..h_{L-1}, and of the last layer only its argmax and the
// mean channels' ReLU mask (bytes). Without gradients (acting) nothing is
// saved, each chunk's rows are scratch that the next chunk reuses, and no
// argmax is kept.
// The samples are processed in chunks of max(1, chunk_rows / P) samples
// (each chunk's GEMMs and passes before the next chunk's), so that a chunk's
// rows stay in cache between a GEMM and the pass that reads them; the weight
// gradients are accumulated chunk by chunk in order. Bias gradients are
// summed per sample, then over samples in order: the result does not depend
// on the number of threads (it does, within float rounding, on chunk_rows).
// Preconditions (checked): CPU float tensors, L >= 1 layers, matching
// widths, 0 <= cm <= C_L, P >= 1, chunk_rows >= 1. x may require a gradient.
// Threading: stateless; uses torch's intra-op threads (at::parallel_for).
#pragma once

#include <vector>

#include <torch/torch.h>

namespace e2eaff::learner {

// Rows per chunk by default: measured in docs/PERFORMANCE_learner.md.
inline constexpr int64_t kPointMlpChunkRows = 2048;

torch::Tensor PointMlpMaxMeanPool(const torch::Tensor& x, const std::vector<torch::Tensor>& weights,
                                  const std::vector<torch::Tensor>& biases, int64_t max_channels,
                                  int64_t chunk_rows = kPointMlpChunkRows);

}  // namespace e2eaff::learner
