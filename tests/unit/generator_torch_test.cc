// The generator's LibTorch pieces: hand-written attention and its biases, DDPM/DDIM samplers.

#include <gtest/gtest.h>

#include <cmath>

#include "generator/torch/attention.h"
#include "generator/torch/diffusion.h"

namespace duet::gen {
namespace {

TEST(AttentionTest, ShapesWeightsAndKeyPaddingMask) {
  torch::manual_seed(1);
  MultiHeadAttention mha(16, 4);
  const torch::Tensor q = torch::randn({2, 5, 16}), kv = torch::randn({2, 7, 16});
  torch::Tensor w;
  const torch::Tensor y = mha->forward(q, kv, {}, {}, &w);
  EXPECT_EQ(y.sizes(), (std::vector<int64_t>{2, 5, 16}));
  EXPECT_EQ(w.sizes(), (std::vector<int64_t>{2, 4, 5, 7}));
  EXPECT_TRUE(torch::allclose(w.sum(-1), torch::ones({2, 4, 5})));
  // Masking key 3 of batch item 0: its weight is zero, and what it holds cannot matter.
  torch::Tensor mask = torch::zeros({2, 7}, torch::kBool);
  mask[0][3] = true;
  const torch::Tensor y1 = mha->forward(q, kv, {}, mask, &w);
  EXPECT_EQ(w[0].select(-1, 3).abs().max().item<float>(), 0.0f);
  EXPECT_GT(w[1].select(-1, 3).abs().max().item<float>(), 0.0f);
  torch::Tensor kv2 = kv.clone();
  kv2[0][3] = 100.0;
  const torch::Tensor y2 = mha->forward(q, kv2, {}, mask);
  EXPECT_TRUE(torch::allclose(y1[0], y2[0], 1e-5, 1e-6));
  EXPECT_FALSE(torch::allclose(y1, mha->forward(q, kv2)));
}

TEST(AttentionTest, BiasMasksPerHead) {
  MultiHeadAttention mha(8, 2);
  const torch::Tensor x = torch::randn({1, 4, 8});
  // Head 0 may only look at itself; head 1 is free.
  torch::Tensor bias = torch::zeros({2, 4, 4});
  bias[0] = torch::full({4, 4}, -std::numeric_limits<float>::infinity());
  bias[0].fill_diagonal_(0.0);
  torch::Tensor w;
  mha->forward(x, x, bias, {}, &w);
  EXPECT_TRUE(torch::allclose(w[0][0], torch::eye(4)));
  EXPECT_GT((w[0][1] - torch::eye(4)).abs().max().item<float>(), 0.01f);
}

TEST(AttentionTest, RelativePositionBiasLooksUpClippedOffsets) {
  RelativePositionBias rpb(3, 2);
  {
    torch::NoGradGuard no_grad;
    rpb->table.copy_(torch::arange(15, torch::kFloat).view({3, 5}));
  }
  const torch::Tensor b = rpb(4, 6);
  ASSERT_EQ(b.sizes(), (std::vector<int64_t>{3, 4, 6}));
  for (int64_t h = 0; h < 3; ++h) {
    for (int64_t i = 0; i < 4; ++i) {
      for (int64_t j = 0; j < 6; ++j) {
        const int64_t rel = std::clamp<int64_t>(j - i, -2, 2) + 2;
        EXPECT_EQ(b[h][i][j].item<float>(), static_cast<float>(h * 5 + rel));
      }
    }
  }
}

TEST(AttentionTest, PeriodicBiasIsFlatWithinAPeriod) {
  const torch::Tensor b = PeriodicBias(4, 6, 6, 3);
  ASSERT_EQ(b.sizes(), (std::vector<int64_t>{4, 6, 6}));
  EXPECT_EQ(b[0][0][2].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(b[0][0][3].item<float>(), -std::pow(2.0f, -2.0f));  // head 1 of 4: slope 2^-2
  EXPECT_FLOAT_EQ(b[3][5][0].item<float>(), -1 * std::pow(2.0f, -8.0f));
  EXPECT_TRUE(torch::equal(b, b.transpose(1, 2)));  // bidirectional
}

// x0 ~ N(mu, s^2) in 1-D: the exact denoiser is known, so a correct sampler must reproduce the
// data distribution.
struct Gaussian {
  double mu = 2.0, s = 0.5;
  torch::Tensor Eps(const NoiseSchedule& sch, const torch::Tensor& x, int64_t t) const {
    const double a = sch.alphas_cumprod[t].item<double>();
    return std::sqrt(1 - a) * (x - std::sqrt(a) * mu) / (a * s * s + 1 - a);
  }
  torch::Tensor X0(const NoiseSchedule& sch, const torch::Tensor& x, int64_t t) const {
    const double a = sch.alphas_cumprod[t].item<double>();
    return (x - std::sqrt(1 - a) * Eps(sch, x, t)) / std::sqrt(a);
  }
};

TEST(DiffusionTest, SamplersRecoverAKnownDistribution) {
  // A fine schedule, where discretisation error is small: the samples must have the data's
  // mean and spread.
  const NoiseSchedule sch = NoiseSchedule::Linear(1000, 1e-4, 0.02);
  const Gaussian g;
  auto eps = [&](const torch::Tensor& x, int64_t t) { return g.Eps(sch, x, t); };
  auto x0 = [&](const torch::Tensor& x, int64_t t) { return g.X0(sch, x, t); };
  at::Generator gen = at::detail::createCPUGenerator(42);
  struct Run { const char* name; torch::Tensor x; };
  std::vector<Run> runs = {
      {"ddpm eps", SampleDdpm(sch, eps, Prediction::kEpsilon, {20000}, gen)},
      {"ddpm x0", SampleDdpm(sch, x0, Prediction::kSample, {20000}, gen)},
      {"ddim-200 eta 0", SampleDdim(sch, eps, Prediction::kEpsilon, {20000}, 200, 0.0, gen)},
      {"ddim-200 eta 1 x0", SampleDdim(sch, x0, Prediction::kSample, {20000}, 200, 1.0, gen)},
  };
  for (const Run& r : runs) {
    EXPECT_NEAR(r.x.mean().item<double>(), g.mu, 0.02) << r.name;
    EXPECT_NEAR(r.x.std().item<double>(), g.s, 0.02) << r.name;
  }
}

TEST(DiffusionTest, OnLdasCoarseScheduleAPointMassIsHitExactly) {
  // With data at a single point the reverse posterior is exact at any step size: every sampler
  // must land on it, whatever the noise.
  const NoiseSchedule sch = NoiseSchedule::Linear(150, 0.01, 0.7);  // LDA's schedule
  EXPECT_LT(sch.alphas_cumprod[149].item<double>(), 1e-10);
  Gaussian point;
  point.s = 0;
  auto eps = [&](const torch::Tensor& x, int64_t t) { return point.Eps(sch, x, t); };
  at::Generator gen = at::detail::createCPUGenerator(3);
  for (const torch::Tensor& x : {SampleDdpm(sch, eps, Prediction::kEpsilon, {1000}, gen),
                                 SampleDdim(sch, eps, Prediction::kEpsilon, {1000}, 10, 0.0, gen),
                                 SampleDdim(sch, eps, Prediction::kEpsilon, {1000}, 30, 1.0, gen)}) {
    EXPECT_LT((x - point.mu).abs().max().item<double>(), 1e-4);
  }
}

TEST(DiffusionTest, ASeedReproducesBitForBit) {
  const NoiseSchedule sch = NoiseSchedule::Linear(150, 0.01, 0.7);
  const Gaussian g;
  auto eps = [&](const torch::Tensor& x, int64_t t) { return g.Eps(sch, x, t); };
  auto run = [&](uint64_t seed) {
    at::Generator gen = at::detail::createCPUGenerator(seed);
    return SampleDdim(sch, eps, Prediction::kEpsilon, {8, 30}, 25, 0.5, gen);
  };
  EXPECT_TRUE(torch::equal(run(7), run(7)));
  EXPECT_FALSE(torch::equal(run(7), run(8)));
  EXPECT_EQ(DdimSteps(150, 5), (std::vector<int64_t>{149, 112, 75, 37, 0}));
}

}  // namespace
}  // namespace duet::gen
