// The actor-critic's per-point backbone and its pooling as one operator
// (internal header: includes torch).
//
// PointMlpMaxMeanPool(x[B,P,Cin], weights, biases, cm) -> [B,C]:
//   h_0 = x, h_i = relu(h_{i-1} W_iᵀ + b_i) (W_i [C_i, C_{i-1}], b_i [C_i]),
//   out = MaxMeanPool(h_L, cm) (point_ops.h: max over channels [0, cm), mean
//   over the rest; the max's gradient goes to the first point holding it).
// The same values as Linear + relu_ per layer and MaxMeanPool, up to float
// summation order (GEMM kernels chosen by shape, the mean, the bias
// gradients), in one autograd node: per layer one GEMM and one pass that
// adds the bias and applies the ReLU in place (the last pass also pools,
// sample by sample while its rows are in cache); backward per layer one pass
// for the ReLU mask and the bias gradient, and the GEMMs. The module ops make
// about twice the passes over [B*P, C] and a node per op. Without gradients
// (acting) nothing is saved and no argmax is kept.
// Bias gradients are summed per sample, then over samples in order: the
// result does not depend on the number of threads.
// Preconditions (checked): CPU float tensors, L >= 1 layers, matching
// widths, 0 <= cm <= C_L, P >= 1. x may require a gradient.
// Threading: stateless; uses torch's intra-op threads (at::parallel_for).
#pragma once

#include <vector>

#include <torch/torch.h>

namespace e2eaff::learner {

torch::Tensor PointMlpMaxMeanPool(const torch::Tensor& x, const std::vector<torch::Tensor>& weights,
                                  const std::vector<torch::Tensor>& biases, int64_t max_channels);

}  // namespace e2eaff::learner
