// Point ops against brute force, CP permutation equivariance, gradient flow,
// and the CP fitting a synthetic ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "learner/networks.h"
#include "learner/point_mlp_pool.h"
#include "learner/point_ops.h"

namespace e2eaff::learner {
namespace {

torch::Tensor RandomCloud(int64_t B, int64_t N, uint64_t seed) {
  torch::manual_seed(seed);
  return torch::rand({B, N, 3});
}

TEST(PointOps, FpsMatchesBruteForce) {
  torch::Tensor x = RandomCloud(3, 200, 1);
  torch::Tensor idx = FarthestPointSample(x, 50);
  for (int64_t b = 0; b < 3; ++b) {
    torch::Tensor xb = x[b].contiguous();
    auto p = xb.accessor<float, 2>();
    std::vector<int64_t> chosen = {0};
    while (chosen.size() < 50) {
      double best = -1;
      int64_t bi = -1;
      for (int64_t i = 0; i < 200; ++i) {
        double dmin = 1e30;
        for (int64_t c : chosen) {
          double d = 0;
          for (int k = 0; k < 3; ++k) d += (p[i][k] - p[c][k]) * (p[i][k] - p[c][k]);
          dmin = std::min(dmin, d);
        }
        if (dmin > best) { best = dmin; bi = i; }
      }
      chosen.push_back(bi);
    }
    for (int s = 0; s < 50; ++s) EXPECT_EQ(idx[b][s].item<int64_t>(), chosen[s]) << "b=" << b << " s=" << s;
  }
  EXPECT_TRUE(torch::equal(idx, FarthestPointSampleTensor(x, 50)));
}

TEST(PointOps, BallQueryMatchesBruteForce) {
  torch::Tensor x = RandomCloud(2, 300, 2);
  torch::Tensor c = Gather(x, FarthestPointSample(x, 40));
  const float r = 0.2f;
  const int64_t k = 8;
  torch::Tensor g = BallQuery(x, c, r, k);
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t s = 0; s < 40; ++s) {
      std::vector<int64_t> in;
      for (int64_t i = 0; i < 300; ++i) {
        float d = (x[b][i] - c[b][s]).pow(2).sum().item<float>();
        if (d < r * r) in.push_back(i);
      }
      ASSERT_FALSE(in.empty());
      for (int64_t t = 0; t < k; ++t)
        EXPECT_EQ(g[b][s][t].item<int64_t>(), t < static_cast<int64_t>(in.size()) ? in[t] : in[0]);
    }
  EXPECT_TRUE(torch::equal(g, BallQueryTensor(x, c, r, k)));
}

TEST(PointOps, ThreeNNInterpolationMatchesBruteForce) {
  torch::Tensor dense = RandomCloud(2, 100, 3), sparse = RandomCloud(2, 20, 4);
  torch::Tensor feats = torch::randn({2, 20, 5});
  auto [idx, w] = ThreeNN(dense, sparse);
  torch::Tensor out = Interpolate(feats, idx, w);
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t n = 0; n < 100; ++n) {
      std::vector<std::pair<double, int64_t>> d;
      for (int64_t s = 0; s < 20; ++s) d.push_back({(dense[b][n] - sparse[b][s]).pow(2).sum().item<double>(), s});
      std::sort(d.begin(), d.end());
      double wsum = 0, wr[3];
      for (int t = 0; t < 3; ++t) { wr[t] = 1.0 / (std::sqrt(d[t].first) + 1e-8); wsum += wr[t]; }
      for (int64_t ch = 0; ch < 5; ++ch) {
        double e = 0;
        for (int t = 0; t < 3; ++t) e += wr[t] / wsum * feats[b][d[t].second][ch].item<double>();
        EXPECT_NEAR(out[b][n][ch].item<double>(), e, 1e-5);
      }
      for (int t = 0; t < 3; ++t) EXPECT_EQ(idx[b][n][t].item<int64_t>(), d[t].second);
    }
  auto [i2, w2] = ThreeNNTensor(dense, sparse);
  EXPECT_TRUE(torch::equal(idx, i2));
  EXPECT_TRUE(torch::allclose(w, w2, 1e-6, 1e-6));
}

ContactPredictorConfig SmallCp(int k) {
  ContactPredictorConfig c;
  c.sa = {{32, 0.3f, k, {16, 16}}, {8, 0.6f, k, {32}}};
  c.fp = {{32}, {16}};
  c.head_width = 16;
  return c;
}

TEST(PointOps, MaxMeanPoolEqualsTheTensorOpsForwardAndBackward) {
  torch::manual_seed(3);
  for (int64_t cm : {0, 5, 12, 16}) {
    torch::Tensor x = torch::randn({3, 37, 16});
    torch::Tensor a = x.clone().requires_grad_(true), b = x.clone().requires_grad_(true);
    torch::Tensor ya = MaxMeanPool(a, cm), yb = MaxMeanPoolTensor(b, cm);
    ASSERT_EQ(ya.sizes(), yb.sizes());
    EXPECT_TRUE(torch::allclose(ya, yb, 1e-6, 1e-6)) << "cm " << cm;
    torch::Tensor w = torch::randn(ya.sizes());
    (ya * w).sum().backward();
    (yb * w).sum().backward();
    EXPECT_TRUE(torch::allclose(a.grad(), b.grad(), 1e-6, 1e-7)) << "cm " << cm;
    // The max channels' gradient lands on exactly one point per channel.
    if (cm > 0) {
      EXPECT_EQ((a.grad().narrow(2, 0, cm) != 0).sum().item<int64_t>(), 3 * cm);
    }
  }
  // A non-contiguous input (a narrow of the channels) gives the same result.
  torch::Tensor wide = torch::randn({2, 9, 20});
  EXPECT_TRUE(torch::allclose(MaxMeanPool(wide.narrow(2, 2, 16), 8), MaxMeanPoolTensor(wide.narrow(2, 2, 16), 8)));
}

// The fused backbone against Linear + relu_ per layer + MaxMeanPool: the same
// output and gradients (x, weights, biases) up to float rounding, for every
// split of max and mean channels, one and three layers; ReLU zeros in the
// last layer (negative biases) exercise the masked max; the bias gradients
// do not depend on the number of threads, and chunks of samples change only
// the weight gradients' summation order; without grad nothing is recorded.
TEST(PointOps, PointMlpMaxMeanPoolEqualsTheModuleOps) {
  torch::manual_seed(4);
  for (std::vector<int64_t> widths : {std::vector<int64_t>{12}, std::vector<int64_t>{16, 8, 12}}) {
    for (int64_t cm : {int64_t{0}, int64_t{5}, widths.back()}) {
      torch::Tensor x0 = torch::randn({3, 29, 9});
      std::vector<torch::Tensor> w0, b0;
      int64_t c = 9;
      for (int64_t wd : widths) {
        w0.push_back(torch::randn({wd, c}) * 0.4);
        b0.push_back(torch::randn({wd}) * 0.5 - 0.3);
        c = wd;
      }
      auto leaves = [](const std::vector<torch::Tensor>& v) {
        std::vector<torch::Tensor> out;
        for (const auto& t : v) out.push_back(t.clone().requires_grad_(true));
        return out;
      };
      torch::Tensor xa = x0.clone().requires_grad_(true), xb = x0.clone().requires_grad_(true);
      std::vector<torch::Tensor> wa = leaves(w0), ba = leaves(b0), wb = leaves(w0), bb = leaves(b0);
      torch::Tensor ya = PointMlpMaxMeanPool(xa, wa, ba, cm);
      torch::Tensor h = xb.view({-1, 9});
      for (size_t i = 0; i < widths.size(); ++i) h = torch::relu(torch::addmm(bb[i], h, wb[i].t()));
      torch::Tensor yb = MaxMeanPoolTensor(h.view({3, 29, -1}), cm);
      ASSERT_EQ(ya.sizes(), yb.sizes());
      EXPECT_TRUE(torch::allclose(ya, yb, 1e-5, 1e-6)) << "cm " << cm << " layers " << widths.size();
      torch::Tensor g = torch::randn(ya.sizes());
      (ya * g).sum().backward();
      (yb * g).sum().backward();
      EXPECT_TRUE(torch::allclose(xa.grad(), xb.grad(), 1e-4, 1e-6)) << "x, cm " << cm;
      for (size_t i = 0; i < widths.size(); ++i) {
        EXPECT_TRUE(torch::allclose(wa[i].grad(), wb[i].grad(), 1e-4, 1e-5)) << "weight " << i << " cm " << cm;
        EXPECT_TRUE(torch::allclose(ba[i].grad(), bb[i].grad(), 1e-4, 1e-5)) << "bias " << i << " cm " << cm;
      }
      EXPECT_GT((h == 0).sum().item<int64_t>(), 0);  // some ReLUs cut
      if (cm == 0 && widths.size() == 3) {
        // The same gradients bit for bit on 1 and 2 intra-op threads.
        const int threads = torch::get_num_threads();
        std::vector<torch::Tensor> grads;
        for (int t : {1, 2}) {
          torch::set_num_threads(t);
          std::vector<torch::Tensor> wc = leaves(w0), bc = leaves(b0);
          (PointMlpMaxMeanPool(x0, wc, bc, cm) * g).sum().backward();
          grads.push_back(torch::cat({wc[1].grad().flatten(), bc[0].grad(), bc[2].grad()}));
        }
        torch::set_num_threads(threads);
        EXPECT_TRUE(torch::equal(grads[0], grads[1]));
      }
      // In chunks of 1 and 2 samples (3 = 2 + 1: a short last chunk): the
      // same output and gradients up to float rounding (the BLAS may pick
      // another kernel for fewer rows; the weight gradients are summed
      // chunk by chunk).
      for (int64_t chunk_rows : {int64_t{29}, int64_t{58}}) {
        torch::Tensor xc = x0.clone().requires_grad_(true);
        std::vector<torch::Tensor> wc = leaves(w0), bc = leaves(b0);
        torch::Tensor yc = PointMlpMaxMeanPool(xc, wc, bc, cm, chunk_rows);
        EXPECT_TRUE(torch::allclose(yc, ya, 1e-5, 1e-6)) << "chunk rows " << chunk_rows;
        (yc * g).sum().backward();
        EXPECT_TRUE(torch::allclose(xc.grad(), xa.grad(), 1e-5, 1e-6)) << "x, chunk rows " << chunk_rows;
        for (size_t i = 0; i < widths.size(); ++i) {
          EXPECT_TRUE(torch::allclose(wc[i].grad(), wa[i].grad(), 1e-5, 1e-5)) << "weight " << i;
          EXPECT_TRUE(torch::allclose(bc[i].grad(), ba[i].grad(), 1e-5, 1e-5)) << "bias " << i;
        }
      }
    }
  }
  // Without gradients: the same values and no graph.
  torch::Tensor x = torch::randn({2, 7, 9});
  std::vector<torch::Tensor> w = {torch::randn({4, 9}).requires_grad_(true)}, b = {torch::zeros({4})};
  torch::Tensor with = PointMlpMaxMeanPool(x, w, b, 2);
  torch::NoGradGuard ng;
  torch::Tensor without = PointMlpMaxMeanPool(x, w, b, 2);
  EXPECT_FALSE(without.requires_grad());
  EXPECT_TRUE(torch::equal(with.detach(), without));
  EXPECT_THROW(PointMlpMaxMeanPool(x, {torch::randn({4, 8})}, {torch::zeros({4})}, 2), c10::Error);
  EXPECT_THROW(PointMlpMaxMeanPool(x, w, b, 2, 0), c10::Error);
  // Without gradients in chunks (scratch rows reused): the same values.
  EXPECT_TRUE(torch::allclose(PointMlpMaxMeanPool(x, w, b, 2, 7), without, 1e-5, 1e-6));
}

TEST(ContactPredictor, OutputsPermuteWithInputs) {
  // PointNet++ is equivariant only up to FPS's start point and ball query's
  // index-order cut-off: fix index 0 and make k >= N so neither matters.
  // Eval mode so BN does not couple the points through batch statistics.
  torch::manual_seed(5);
  ContactPredictor cp(SmallCp(64));
  cp->eval();
  torch::Tensor pts = torch::cat({torch::rand({1, 64, 3}), (torch::rand({1, 64, 1}) > 0.5).to(torch::kFloat)}, -1);
  std::vector<int64_t> perm(64);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 g(3);
  std::shuffle(perm.begin() + 1, perm.end(), g);
  torch::Tensor p = torch::tensor(perm);
  torch::NoGradGuard ng;
  torch::Tensor a = cp->forward(pts);
  torch::Tensor b = cp->forward(pts.index_select(1, p));
  EXPECT_TRUE(torch::allclose(a.index_select(1, p), b, 1e-5, 1e-5));
  EXPECT_GT((a.max() - a.min()).item<float>(), 0.f);  // not a constant map
}

TEST(ContactPredictor, InferenceWithFoldedBatchNormEqualsTheModulePath) {
  // Without grad, eval mode folds each batch norm into its layer's weights;
  // with grad it runs the BatchNorm modules. Moved running statistics and
  // non-trivial affine parameters, so the fold has something to fold.
  torch::manual_seed(6);
  ContactPredictor cp(SmallCp(16));
  torch::Tensor pts = torch::cat({torch::rand({2, 64, 3}), (torch::rand({2, 64, 1}) > 0.5).to(torch::kFloat)}, -1);
  {
    torch::NoGradGuard ng;
    for (auto& kv : cp->named_parameters())
      if (kv.key().find(".bn") != std::string::npos) kv.value().uniform_(0.5, 1.5);
    cp->train();
    for (int i = 0; i < 5; ++i) cp->forward(pts * (1.0 + 0.3 * i));
  }
  cp->eval();
  torch::Tensor module_path = cp->forward(pts).detach();
  torch::Tensor folded;
  {
    torch::NoGradGuard ng;
    folded = cp->forward(pts);
  }
  EXPECT_TRUE(torch::allclose(folded, module_path, 1e-5, 1e-6)) << (folded - module_path).abs().max().item<float>();
  EXPECT_GT((module_path.max() - module_path.min()).item<float>(), 1e-3f);
}

// A small actor-critic (the method's shape, narrow widths).
ActorCriticConfig SmallAc() {
  ActorCriticConfig acc;
  acc.point_mlp = {16, 16};
  acc.pool_max_channels = 8;
  acc.global_mlp = {16, 8};
  acc.head_mlp = {16, 8};
  return acc;
}

TEST(Networks, GradientsReachEveryParameter) {
  torch::manual_seed(6);
  ContactPredictor cp(SmallCp(8));
  cp->train();
  torch::Tensor pts = torch::cat({torch::rand({2, 64, 3}), (torch::rand({2, 64, 1}) > 0.5).to(torch::kFloat)}, -1);
  cp->forward(pts).pow(2).sum().backward();
  for (const auto& kv : cp->named_parameters()) {
    ASSERT_TRUE(kv.value().grad().defined()) << kv.key();
    EXPECT_GT(kv.value().grad().abs().sum().item<double>(), 0.0) << kv.key();
  }
  ActorCriticConfig acc = SmallAc();
  ActorCritic ac(acc, 40, 49);
  torch::Tensor cloud = torch::randn({3, 40, 6}), state = torch::randn({3, 49});
  PolicyOut o = ac->Evaluate(cloud, state);
  EXPECT_EQ(o.mean.sizes(), (std::vector<int64_t>{3, 11}));
  EXPECT_EQ(o.value.sizes(), (std::vector<int64_t>{3}));
  EXPECT_TRUE(torch::allclose(o.log_std.exp(), torch::ones({11})));  // init std 1
  torch::Tensor a = torch::randn({3, 11});
  ((a - o.mean).pow(2).sum() + o.value.pow(2).sum() + o.log_std.sum()).backward();
  for (const auto& kv : ac->named_parameters()) {
    ASSERT_TRUE(kv.value().grad().defined()) << kv.key();
    EXPECT_GT(kv.value().grad().abs().sum().item<double>(), 0.0) << kv.key();
  }
}

// The CPU float path (the first layer folded onto the stored cloud with a
// per-sample centroid bias, the fused node in chunks) against the module
// path on the [c, xyz - c, f] input, which a double-precision copy takes:
// the same outputs and parameter gradients up to float rounding, with a
// cloud far from the origin (the centroid term is then large).
TEST(Networks, FoldedFirstLayerEqualsThePerPointInput) {
  ActorCriticConfig acc = SmallAc();
  torch::manual_seed(8);
  ActorCritic fused(acc, 40, 49);
  torch::manual_seed(8);
  ActorCritic reference(acc, 40, 49);
  reference->to(torch::kDouble);
  torch::Tensor cloud = torch::randn({5, 40, 6}), state = torch::randn({5, 49});
  cloud.narrow(2, 0, 3).add_(torch::tensor({1.5f, -0.7f, 0.9f}));
  const PolicyOut f = fused->Evaluate(cloud, state);
  const PolicyOut r = reference->Evaluate(cloud.to(torch::kDouble), state.to(torch::kDouble));
  EXPECT_TRUE(torch::allclose(f.mean, r.mean.to(torch::kFloat), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(f.value, r.value.to(torch::kFloat), 1e-4, 1e-5));
  torch::Tensor a = torch::randn({5, 11});
  ((a - f.mean).pow(2).sum() + f.value.pow(2).sum()).backward();
  ((a.to(torch::kDouble) - r.mean).pow(2).sum() + r.value.pow(2).sum()).backward();
  const auto rp = reference->named_parameters();
  for (const auto& kv : fused->named_parameters()) {
    if (kv.key() == "log_std") continue;
    const torch::Tensor gr = rp[kv.key()].grad().to(torch::kFloat);
    ASSERT_TRUE(kv.value().grad().defined()) << kv.key();
    EXPECT_TRUE(torch::allclose(kv.value().grad(), gr, 1e-3, 1e-4 * (1 + gr.abs().max().item<double>())))
        << kv.key() << " max diff " << (kv.value().grad() - gr).abs().max().item<double>();
  }
}

// actor_critic.critic_backbone_grad = false: the value loss trains the
// critic head only; the actor's losses still train the backbone; the
// outputs are those of the shared network.
TEST(Networks, DetachedCriticLeavesTheBackboneToTheActor) {
  ActorCriticConfig acc = SmallAc();
  torch::manual_seed(7);
  ActorCritic shared(acc, 40, 49);
  acc.critic_backbone_grad = false;
  torch::manual_seed(7);
  ActorCritic detached(acc, 40, 49);
  torch::Tensor cloud = torch::randn({3, 40, 6}), state = torch::randn({3, 49});
  PolicyOut s = shared->Evaluate(cloud, state), d = detached->Evaluate(cloud, state);
  EXPECT_TRUE(torch::equal(s.value, d.value));
  EXPECT_TRUE(torch::equal(s.mean, d.mean));
  auto backbone_grad = [](ActorCritic& ac) {
    double g = 0;
    for (const auto& kv : ac->named_parameters())
      if (kv.key().rfind("point_mlp", 0) == 0 || kv.key().rfind("global_mlp", 0) == 0)
        g += kv.value().grad().defined() ? kv.value().grad().abs().sum().item<double>() : 0.0;
    return g;
  };
  s.value.pow(2).sum().backward();
  d.value.pow(2).sum().backward();
  EXPECT_GT(backbone_grad(shared), 0.0);
  EXPECT_EQ(backbone_grad(detached), 0.0);
  for (const auto& kv : detached->named_parameters()) {
    if (kv.key().rfind("critic", 0) == 0) {
      EXPECT_GT(kv.value().grad().abs().sum().item<double>(), 0.0) << kv.key();
    }
  }
  detached->Evaluate(cloud, state).mean.pow(2).sum().backward();
  EXPECT_GT(backbone_grad(detached), 0.0);
  // ScaleValueOutput(k): values k times, actions unchanged.
  torch::NoGradGuard ng;
  const PolicyOut before = shared->Evaluate(cloud, state);
  shared->ScaleValueOutput(0.25f);
  const PolicyOut after = shared->Evaluate(cloud, state);
  EXPECT_TRUE(torch::allclose(after.value, 0.25 * before.value, 1e-6, 1e-7));
  EXPECT_TRUE(torch::equal(after.mean, before.mean));
}

// actor_critic.value_norm: the value is the raw output de-normalised by
// the returns' debiased moments; folding in new returns moves the moments
// and leaves every value unchanged (the output layer absorbs the change).
TEST(Networks, ValueNormMovesTheMomentsAndPreservesTheValues) {
  ActorCriticConfig acc = SmallAc();
  acc.value_norm = true;
  acc.value_norm_decay = 0.9f;
  torch::manual_seed(8);
  ActorCritic ac(acc, 40, 49);
  torch::NoGradGuard ng;
  torch::Tensor cloud = torch::randn({6, 40, 6}), state = torch::randn({6, 49});
  PolicyOut before = ac->Evaluate(cloud, state);
  EXPECT_EQ(ac->ValueNormMeanStd(), std::make_pair(0.0, 1.0));
  EXPECT_TRUE(torch::equal(before.value, before.value_raw));
  ac->UpdateValueNorm(torch::tensor({40.f, 60.f}));  // mean 50, std 10
  auto [mu, sigma] = ac->ValueNormMeanStd();
  EXPECT_NEAR(mu, 50.0, 1e-4);  // the first batch's own moments (debiased)
  EXPECT_NEAR(sigma, 10.0, 1e-4);
  PolicyOut after = ac->Evaluate(cloud, state);
  EXPECT_TRUE(torch::allclose(after.value, before.value, 1e-4, 1e-4));
  EXPECT_TRUE(torch::allclose(after.value_raw, (before.value - 50) / 10, 1e-4, 1e-4));
  EXPECT_TRUE(torch::equal(after.mean, before.mean));
  ac->UpdateValueNorm(torch::tensor({0.f, 0.f}));
  // m1 = (0.9 * 0.1 * 50) / (0.9 * 0.1 + 0.1), m2 likewise with 2500 + 100.
  const double w = 0.9 * 0.1 + 0.1, m1 = 0.09 * 50 / w, m2 = 0.09 * 2600 / w;
  std::tie(mu, sigma) = ac->ValueNormMeanStd();
  EXPECT_NEAR(mu, m1, 1e-4);
  EXPECT_NEAR(sigma, std::sqrt(m2 - m1 * m1), 1e-4);
  EXPECT_TRUE(torch::allclose(ac->Evaluate(cloud, state).value, before.value, 1e-4, 1e-4));
  // ScaleValueOutput(k) scales the moments: values k times, raw unchanged.
  const PolicyOut pre = ac->Evaluate(cloud, state);
  ac->ScaleValueOutput(0.5f);
  const PolicyOut post = ac->Evaluate(cloud, state);
  EXPECT_TRUE(torch::allclose(post.value, 0.5 * pre.value, 1e-4, 1e-4));
  EXPECT_TRUE(torch::equal(post.value_raw, pre.value_raw));
}

TEST(ContactPredictor, FitsSyntheticGroundTruth) {
  torch::manual_seed(7);
  ContactPredictorConfig c = SmallCp(16);
  ContactPredictor cp(c);
  torch::optim::Adam opt(cp->parameters(), torch::optim::AdamOptions(3e-3));
  const int B = 4, N = 128;
  torch::Tensor xyz = torch::rand({B, N, 3});
  torch::Tensor mask = (xyz.select(2, 0) > 0.3).to(torch::kFloat).unsqueeze(-1);
  torch::Tensor pts = torch::cat({xyz, mask}, -1);
  // GT: a bump around a corner of each cloud, only on the target part.
  torch::Tensor gt = torch::exp(-(xyz - 0.8).pow(2).sum(-1) / 0.1) * mask.squeeze(-1);
  double first = 0, last = 0;
  for (int it = 0; it < 250; ++it) {
    cp->train();
    torch::Tensor loss = (cp->forward(pts) - gt).pow(2).mean();
    if (it == 0) first = loss.item<double>();
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
  cp->eval();
  {
    torch::NoGradGuard ng;
    last = (cp->forward(pts) - gt).pow(2).mean().item<double>();
  }
  EXPECT_LT(last, 0.01) << "initial " << first;
  EXPECT_LT(last, 0.2 * first);
}

}  // namespace
}  // namespace e2eaff::learner
