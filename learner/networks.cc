#include "learner/networks.h"

#include "learner/point_mlp_pool.h"
#include "learner/point_ops.h"

namespace e2eaff::learner {

SharedMlpImpl::SharedMlpImpl(int in, const std::vector<int>& widths, bool batch_norm, double bn_momentum,
                             double bn_eps) {
  int c = in;
  for (size_t i = 0; i < widths.size(); ++i) {
    linears_.push_back(register_module("lin" + std::to_string(i),
                                       torch::nn::Linear(torch::nn::LinearOptions(c, widths[i]).bias(!batch_norm))));
    if (batch_norm)
      norms_.push_back(register_module(
          "bn" + std::to_string(i),
          torch::nn::BatchNorm1d(torch::nn::BatchNormOptions(widths[i]).momentum(bn_momentum).eps(bn_eps))));
    flops_ += 2.0 * c * widths[i];
    c = widths[i];
  }
}

std::vector<torch::Tensor> SharedMlpImpl::Weights() const {
  std::vector<torch::Tensor> w;
  for (const auto& l : linears_) w.push_back(l->weight);
  return w;
}

std::vector<torch::Tensor> SharedMlpImpl::Biases() const {
  std::vector<torch::Tensor> b;
  for (const auto& l : linears_) b.push_back(l->bias);
  return b;
}

torch::Tensor SharedMlpImpl::forward(torch::Tensor x) {
  if (!norms_.empty() && !is_training() && !torch::GradMode::is_enabled()) {
    // Inference: the batch norm's affine map folded into the layer's weights
    // (one GEMM + one ReLU pass per layer instead of three passes; equal up
    // to float rounding).
    for (size_t i = 0; i < linears_.size(); ++i) {
      const auto& bn = norms_[i];
      const torch::Tensor scale = bn->weight / (bn->running_var + bn->options.eps()).sqrt();
      const torch::Tensor shift = bn->bias - bn->running_mean * scale;
      x = torch::addmm(shift, x, (linears_[i]->weight * scale.unsqueeze(1)).t());
      x = torch::relu_(x);
    }
    return x;
  }
  for (size_t i = 0; i < linears_.size(); ++i) {
    x = linears_[i]->forward(x);
    if (!norms_.empty()) x = norms_[i]->forward(x);
    x = torch::relu_(x);  // in place: neither Linear nor BN backward needs this tensor
  }
  return x;
}

ContactPredictorImpl::ContactPredictorImpl(const ContactPredictorConfig& config) : config_(config) {
  const int in_feat = 4;  // normalised xyz + mask
  std::vector<int> level_ch = {in_feat};
  int c = in_feat;
  for (size_t i = 0; i < config.sa.size(); ++i) {
    sa_mlps_.push_back(register_module("sa" + std::to_string(i),
                                       SharedMlp(c + 3, config.sa[i].mlp, true, config.bn_momentum, config.bn_eps)));
    c = config.sa[i].mlp.back();
    level_ch.push_back(c);
  }
  // fp[j] maps level L=n-j (sparse, c channels) onto level L-1 (skip).
  const size_t n = config.sa.size();
  for (size_t j = 0; j < config.fp.size(); ++j) {
    const int skip = level_ch[n - 1 - j];
    fp_mlps_.push_back(register_module("fp" + std::to_string(j),
                                       SharedMlp(c + skip, config.fp[j], true, config.bn_momentum, config.bn_eps)));
    c = config.fp[j].back();
  }
  head_bn_ = register_module("head_bn", SharedMlp(c, std::vector<int>{config.head_width}, true, config.bn_momentum, config.bn_eps));
  head1_ = register_module("head1", torch::nn::Linear(config.head_width, config.head_width));
  head2_ = register_module("head2", torch::nn::Linear(config.head_width, 1));
}

double ContactPredictorImpl::ForwardFlops(int64_t n) const {
  double f = 0;
  std::vector<int64_t> pts = {n};
  for (size_t i = 0; i < config_.sa.size(); ++i) {
    f += sa_mlps_[i]->Flops() * config_.sa[i].npoint * config_.sa[i].k;
    pts.push_back(config_.sa[i].npoint);
  }
  const size_t L = config_.sa.size();
  for (size_t j = 0; j < fp_mlps_.size(); ++j) f += fp_mlps_[j]->Flops() * pts[L - 1 - j];
  f += head_bn_->Flops() * n + 2.0 * config_.head_width * config_.head_width * n + 2.0 * config_.head_width * n;
  return f;
}

torch::Tensor ContactPredictorImpl::forward(const torch::Tensor& points) {
  TORCH_CHECK(points.dim() == 3 && points.size(2) == 4, "ContactPredictor: input must be [B,N,4]");
  const int64_t B = points.size(0), N = points.size(1);
  torch::Tensor xyz = points.narrow(2, 0, 3);
  torch::Tensor mask = points.narrow(2, 3, 1);
  if (config_.normalize_xyz) {
    torch::Tensor centre = xyz.mean(1, true);
    torch::Tensor centred = xyz - centre;
    torch::Tensor scale = centred.pow(2).sum(-1).sqrt().amax(1, true).unsqueeze(-1).clamp_min(1e-6);
    xyz = centred / scale;
  }
  xyz = xyz.contiguous();
  std::vector<torch::Tensor> lxyz = {xyz};
  std::vector<torch::Tensor> lfeat = {torch::cat({xyz, mask}, -1)};
  for (size_t i = 0; i < config_.sa.size(); ++i) {
    const auto& sa = config_.sa[i];
    const torch::Tensor& px = lxyz.back();
    const torch::Tensor& pf = lfeat.back();
    torch::Tensor cidx = FarthestPointSample(px, sa.npoint);        // [B,S]
    torch::Tensor cxyz = Gather(px, cidx);                          // [B,S,3]
    torch::Tensor gidx = BallQuery(px, cxyz, sa.radius, sa.k);      // [B,S,k]
    torch::Tensor gxyz = Gather(px, gidx) - cxyz.unsqueeze(2);      // [B,S,k,3]
    torch::Tensor gfeat = Gather(pf, gidx);                         // [B,S,k,C]
    torch::Tensor g = torch::cat({gxyz, gfeat}, -1);
    const int64_t cin = g.size(3);
    torch::Tensor h = sa_mlps_[i]->forward(g.view({-1, cin}));
    h = MaxMeanPool(h.view({B * sa.npoint, sa.k, h.size(1)}), h.size(1)).view({B, sa.npoint, -1});  // all max
    lxyz.push_back(cxyz.contiguous());
    lfeat.push_back(h);
  }
  const size_t L = config_.sa.size();
  torch::Tensor feat = lfeat[L];
  for (size_t j = 0; j < fp_mlps_.size(); ++j) {
    const torch::Tensor& dense = lxyz[L - 1 - j];
    const torch::Tensor& sparse = lxyz[L - j];
    auto [idx, w] = ThreeNN(dense, sparse);
    torch::Tensor interp = Interpolate(feat, idx, w);
    torch::Tensor cat = torch::cat({lfeat[L - 1 - j], interp}, -1);
    const int64_t n = dense.size(1);
    feat = fp_mlps_[j]->forward(cat.view({B * n, -1})).view({B, n, -1});
  }
  torch::Tensor h = head_bn_->forward(feat.view({B * N, -1}));
  h = torch::leaky_relu(head1_->forward(h), config_.leaky_relu_slope);
  return torch::sigmoid(head2_->forward(h)).view({B, N});
}

ActorCriticImpl::ActorCriticImpl(const ActorCriticConfig& config, int points, int state_dim)
    : config_(config), points_(points) {
  point_mlp_ = register_module("point_mlp", SharedMlp(9, config.point_mlp, false, 0.1, 1e-5));
  global_mlp_ = register_module("global_mlp", SharedMlp(config.point_mlp.back(), config.global_mlp, false, 0.1, 1e-5));
  auto make_head = [&](int out) {
    torch::nn::Sequential s;
    int c = config.global_mlp.back() + state_dim;
    for (int w : config.head_mlp) {
      s->push_back(torch::nn::Linear(c, w));
      s->push_back(torch::nn::ELU());
      head_flops_ += 2.0 * c * w;
      c = w;
    }
    auto last = torch::nn::Linear(c, out);
    head_flops_ += 2.0 * c * out;
    if (out > 1) {  // small initial actions: the policy starts near a = 0
      torch::NoGradGuard ng;
      last->weight.mul_(0.01);
      last->bias.zero_();
    }
    s->push_back(last);
    return s;
  };
  actor_ = register_module("actor", make_head(config.action_dim));
  critic_ = register_module("critic", make_head(1));
  log_std_ = register_parameter("log_std", torch::full({config.action_dim}, config.init_log_std));
  if (config.value_norm) value_stats_ = register_buffer("value_stats", torch::zeros({3}, torch::kDouble));
}

std::pair<double, double> ActorCriticImpl::ValueNormMeanStd() const {
  TORCH_CHECK(config_.value_norm, "ActorCritic: value_norm is off");
  const torch::Tensor s = value_stats_.to(torch::kCPU);
  const double w = s[2].item<double>();
  if (w <= 0) return {0.0, 1.0};
  const double mu = s[0].item<double>() / w, m2 = s[1].item<double>() / w;
  // The floor keeps a constant return (a task that pays nothing yet) from
  // dividing by zero; returns here are O(1)-O(100).
  return {mu, std::sqrt(std::max(m2 - mu * mu, 1e-4))};
}

void ActorCriticImpl::UpdateValueNorm(const torch::Tensor& returns) {
  TORCH_CHECK(config_.value_norm, "ActorCritic: value_norm is off");
  TORCH_CHECK(returns.numel() > 0, "ActorCritic: UpdateValueNorm needs returns");
  torch::NoGradGuard ng;
  const auto [mu, sigma] = ValueNormMeanStd();
  const torch::Tensor r = returns.to(torch::kCPU).to(torch::kDouble);
  const double b = config_.value_norm_decay;
  torch::Tensor s = value_stats_.to(torch::kCPU).clone();
  s[0] = b * s[0].item<double>() + (1 - b) * r.mean().item<double>();
  s[1] = b * s[1].item<double>() + (1 - b) * r.pow(2).mean().item<double>();
  s[2] = b * s[2].item<double>() + (1 - b);
  value_stats_.copy_(s);
  const auto [mu2, sigma2] = ValueNormMeanStd();
  // raw' sigma2 + mu2 = raw sigma + mu for raw = W z + b:
  // W' = W sigma / sigma2, b' = (b sigma + mu - mu2) / sigma2.
  auto last = critic_->children().back()->as<torch::nn::Linear>();
  TORCH_CHECK(last != nullptr, "ActorCritic: the critic does not end in a Linear layer");
  last->weight.mul_(sigma / sigma2);
  last->bias.mul_(sigma).add_(mu - mu2).div_(sigma2);
}

void ActorCriticImpl::ScaleValueOutput(float k) {
  torch::NoGradGuard ng;
  if (config_.value_norm) {  // value = raw sigma + mu: the moments scale, the layer stays
    value_stats_.narrow(0, 0, 1).mul_(k);
    value_stats_.narrow(0, 1, 1).mul_(static_cast<double>(k) * k);
    return;
  }
  auto last = critic_->children().back()->as<torch::nn::Linear>();
  TORCH_CHECK(last != nullptr, "ActorCritic: the critic does not end in a Linear layer");
  last->weight.mul_(k);
  last->bias.mul_(k);
}

double ActorCriticImpl::ForwardFlopsPerSample() const {
  return point_mlp_->Flops() * points_ + global_mlp_->Flops() + head_flops_;
}

PolicyOut ActorCriticImpl::Evaluate(const torch::Tensor& cloud, const torch::Tensor& state) {
  TORCH_CHECK(cloud.dim() == 3 && cloud.size(2) == 6, "ActorCritic: cloud must be [B,P,6]");
  const int64_t B = cloud.size(0), P = cloud.size(1);
  torch::Tensor xyz = cloud.narrow(2, 0, 3);
  torch::Tensor mean = xyz.mean(1, true);
  const int64_t C = config_.point_mlp.back(), cm = std::min<int64_t>(config_.pool_max_channels, C);
  torch::Tensor pooled;
  if (cloud.is_cpu() && cloud.scalar_type() == torch::kFloat && P > 0) {  // (the point MLP has biases: no batch norm)
    // The first layer on the per-point input [c, xyz - c, f] (c the centroid)
    // is W_c c + W_x (xyz - c) + W_f f + b = [W_x W_f] [xyz f] + (b + (W_c - W_x) c):
    // one GEMM on the cloud as stored (K = 6, no [B,P,9] copy) and a bias row
    // per sample. One node for the whole point MLP and its pooling.
    std::vector<torch::Tensor> w = point_mlp_->Weights(), b = point_mlp_->Biases();
    const torch::Tensor w_c = w[0].narrow(1, 0, 3), w_x = w[0].narrow(1, 3, 3);
    b[0] = torch::addmm(b[0], mean.squeeze(1), (w_c - w_x).t());  // [B, C_1]
    w[0] = w[0].narrow(1, 3, 6);
    pooled = PointMlpMaxMeanPool(cloud, w, b, cm);
  } else {
    torch::Tensor in = torch::cat({mean.expand({B, P, 3}), xyz - mean, cloud.narrow(2, 3, 3)}, -1);
    pooled = MaxMeanPool(point_mlp_->forward(in.view({B * P, 9})).view({B, P, -1}), cm);
  }
  torch::Tensor g = global_mlp_->forward(pooled);
  torch::Tensor z = torch::cat({g, state}, -1);
  torch::Tensor zc = config_.critic_backbone_grad ? z : torch::cat({g.detach(), state}, -1);
  torch::Tensor raw = critic_->forward(zc).view({B});
  if (!config_.value_norm) return {actor_->forward(z), log_std_, raw, raw};
  const auto [mu, sigma] = ValueNormMeanStd();
  return {actor_->forward(z), log_std_, raw * sigma + mu, raw};
}

}  // namespace e2eaff::learner
