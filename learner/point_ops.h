// Point-cloud operators of PointNet++ on batched tensors (internal header:
// includes torch; only learner/ .cc files, tests and benches include it).
//
// Contract (all shapes batched, float32 xyz, int64 indices):
//  - FarthestPointSample(xyz[B,N,3], S) -> [B,S]: deterministic, starts at
//    index 0, each next point maximises the squared distance to the chosen set
//    (ties -> lowest index). Requires 1 <= S <= N.
//  - BallQuery(xyz[B,N,3], centres[B,S,3], r, k) -> [B,S,k]: the first k point
//    indices (in index order) with squared distance < r^2; unfilled slots
//    repeat the first found index; if none is found, index 0.
//  - ThreeNN(dense[B,N,3], sparse[B,S,3]) -> (idx[B,N,m], weight[B,N,m]) with
//    m = min(3, S): nearest sparse points (ties -> lower index), weights
//    1/(euclidean distance + 1e-8) normalised to sum 1.
//  - Gather(points[B,N,C], idx[B,...]) -> [B,...,C] (differentiable in points).
//  - Interpolate(sparse_feats[B,S,C], idx, weight) -> [B,N,C] (differentiable).
//  - MaxMeanPool(h[B,P,C], cm) -> [B,C]: channels [0, cm) max-pooled over the
//    P points, [cm, C) mean-pooled (differentiable; the max's gradient goes to
//    the first point holding the maximum). One pass each way over h, where
//    max(1) + mean(1) + cat and their backward make about five; equal to them
//    up to the summation order of the mean. CPU float tensors; other devices
//    fall back to the tensor ops.
// On a CPU tensor the index computations run as plain loops (parallel over
// the batch with at::parallel_for); on any other device they run as tensor
// ops (the *Tensor variants, exposed for testing). Indices never carry
// gradients. Threading: stateless, callable from any thread.
#pragma once

#include <utility>

#include <torch/torch.h>

namespace e2eaff::learner {

torch::Tensor FarthestPointSample(const torch::Tensor& xyz, int64_t npoint);
torch::Tensor BallQuery(const torch::Tensor& xyz, const torch::Tensor& centres, float radius, int64_t k);
std::pair<torch::Tensor, torch::Tensor> ThreeNN(const torch::Tensor& dense, const torch::Tensor& sparse);
torch::Tensor Gather(const torch::Tensor& points, const torch::Tensor& idx);
torch::Tensor Interpolate(const torch::Tensor& sparse_feats, const torch::Tensor& idx, const torch::Tensor& weight);
torch::Tensor MaxMeanPool(const torch::Tensor& h, int64_t max_channels);
torch::Tensor MaxMeanPoolTensor(const torch::Tensor& h, int64_t max_channels);  // the tensor-op reference

// Device-generic tensor-op versions (used off the CPU; same results).
torch::Tensor FarthestPointSampleTensor(const torch::Tensor& xyz, int64_t npoint);
torch::Tensor BallQueryTensor(const torch::Tensor& xyz, const torch::Tensor& centres, float radius, int64_t k);
std::pair<torch::Tensor, torch::Tensor> ThreeNNTensor(const torch::Tensor& dense, const torch::Tensor& sparse);

}  // namespace e2eaff::learner
