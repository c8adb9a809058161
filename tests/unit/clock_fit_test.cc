#include "duet/time/clock_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace duet {
namespace {

// A device whose counter ticks at `rate_hz * (1 + ppm/1e6)` per true second, observed with a
// non-negative latency of up to `jitter_ns`.
std::deque<std::pair<int64_t, int64_t>> Observe(double rate_hz, double ppm, int64_t jitter_ns,
                                                int64_t step, int64_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int64_t> lat(0, jitter_ns);
  std::deque<std::pair<int64_t, int64_t>> pts;
  const double ns_per_tick = 1e9 / (rate_hz * (1 + ppm * 1e-6));
  const int64_t t0 = 5'000'000'000'000;  // five thousand seconds of uptime
  for (int64_t i = 0; i < count; ++i) {
    const int64_t x = 1'000'000 + i * step;
    const int64_t y = t0 + static_cast<int64_t>(std::llround(i * step * ns_per_tick)) + lat(rng);
    pts.emplace_back(x, y);
  }
  return pts;
}

TEST(ClockFitTest, LowerEnvelopeRecoversDriftUnderLatencyJitter) {
  // Audio periods of 480 samples, 50 ppm fast, 1 ms of latency jitter, 20 s.
  auto pts = Observe(48000, 50, 1'000'000, 480, 2000, 1);
  FitQuality q;
  auto fit = FitLine(pts, FitMethod::kLowerEnvelope, &q);
  ASSERT_TRUE(fit.has_value());
  const double true_slope = 1e9 / (48000 * (1 + 50e-6));
  EXPECT_NEAR(fit->slope / true_slope - 1, 0, 0.5e-6);  // rate within 0.5 ppm
  // The zero-latency line is recovered to well under one sample (20.8 us).
  for (int64_t i : {int64_t{0}, int64_t{1000}, int64_t{1999}}) {
    const double truth = 5e12 + i * 480 * true_slope;
    EXPECT_NEAR(fit->Map(1'000'000 + i * 480), truth, 5'000) << i;
  }
  EXPECT_GT(q.residual_rms, 100'000);  // the jitter is really there
}

TEST(ClockFitTest, HalfASecondPastTheCutTheFitIsSampleAccurate) {
  // The recorder cuts audio once half a second of data past the cut point has arrived; with
  // three seconds before it and 0.25 ms of htimestamp jitter the cut is within a third of a sample
  // (20.8 us at 48 kHz) in every one of 50 random windows.
  double worst = 0;
  for (uint32_t seed = 1; seed <= 50; ++seed) {
    auto pts = Observe(48000, 50, 250'000, 480, 350, seed);
    const int64_t x = 1'000'000 + 300 * 480;
    const double truth = 5e12 + 300 * 480 * (1e9 / (48000 * (1 + 50e-6)));
    auto fit = FitLine(pts, FitMethod::kLowerEnvelope).value();
    worst = std::max(worst, std::abs(fit.Map(x) - truth));
  }
  EXPECT_LT(worst, 7'000);
}

TEST(ClockFitTest, LeastSquaresIsBiasedByMeanLatency) {
  auto pts = Observe(120, 0, 3'000'000, 1, 1200, 2);
  auto ls = FitLine(pts, FitMethod::kLeastSquares).value();
  auto le = FitLine(pts, FitMethod::kLowerEnvelope).value();
  const double truth = 5e12;
  EXPECT_NEAR(ls.Map(1'000'000) - truth, 1.5e6, 0.3e6);  // half the jitter range
  EXPECT_NEAR(le.Map(1'000'000) - truth, 0, 0.1e6);
}

TEST(ClockFitTest, InverseUndoesMap) {
  LinearMap m{100, 5e9, 1.0001};
  EXPECT_NEAR(m.Inverse(m.Map(12345.5)), 12345.5, 1e-6);
}

TEST(ClockFitTest, SlidingWindowKeepsNewestPoints) {
  ClockFit fit(100, 10);
  for (int i = 0; i < 1000; ++i) fit.Add(i, int64_t{i} * 1000 + 7);
  EXPECT_EQ(fit.size(), 100u);
  EXPECT_EQ(fit.points().front().first, 900);
  ASSERT_TRUE(fit.valid());
  EXPECT_NEAR(fit.map()->slope, 1000, 1e-9);
  EXPECT_NEAR(fit.map()->Map(2000), 2'000'007, 1e-3);
}

TEST(ClockFitTest, NeedsTwoDistinctPoints) {
  std::deque<std::pair<int64_t, int64_t>> pts{{5, 10}};
  EXPECT_FALSE(FitLine(pts, FitMethod::kLowerEnvelope).has_value());
  pts.emplace_back(5, 11);
  EXPECT_FALSE(FitLine(pts, FitMethod::kLowerEnvelope).has_value());
}

// Device-stamped timestamps: jitter both ways around the event, 1 % late by 5-30 ms and 0.3 %
// early by 1-3 ms, as the hostile simulated studio stamps them.
std::deque<std::pair<int64_t, int64_t>> ObserveStamped(double ns_per_tick, double jitter_ns, int64_t step,
                                                       int64_t count, uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-jitter_ns, jitter_ns), unit(0, 1), late(5e6, 30e6), early(1e6, 3e6);
  std::deque<std::pair<int64_t, int64_t>> pts;
  for (int64_t i = 0; i < count; ++i) {
    double y = 5e12 + static_cast<double>(i * step) * ns_per_tick + jitter(rng);
    const double r = unit(rng);
    if (r < 0.01) y += late(rng);
    else if (r < 0.013) y -= early(rng);
    pts.emplace_back(1'000'000 + i * step, std::llround(y));
  }
  return pts;
}

TEST(ClockFitTest, RobustFitIsUnbiasedUnderTwoSidedJitterWithOutliers) {
  // Audio periods stamped with +-0.1 ms of jitter and outliers, 85 ppm fast, 10 s.
  const double ns_per_sample = 1e9 / (48000 * (1 + 85e-6));
  const auto pts = ObserveStamped(ns_per_sample, 1e5, 480, 1000, 3);
  FitQuality q;
  const LinearMap robust = FitLine(pts, FitMethod::kRobust, &q).value();
  const LinearMap ls = FitLine(pts, FitMethod::kLeastSquares).value();
  const LinearMap envelope = FitLine(pts, FitMethod::kLowerEnvelope).value();
  const double mid_x = 1'000'000 + 500 * 480;
  const double truth = 5e12 + 500 * 480 * ns_per_sample;
  // Within a fifth of a sample (20.8 us) where least squares is pulled late by the outliers and
  // the lower envelope early by the jitter and the early ones.
  EXPECT_NEAR(robust.Map(mid_x), truth, 4'000);
  EXPECT_GT(ls.Map(mid_x) - truth, 100'000);
  EXPECT_LT(envelope.Map(mid_x) - truth, -100'000);
  EXPECT_NEAR(robust.slope / ns_per_sample - 1, 0, 3e-6);
  // The inliers' spread is the jitter's (uniform +-0.1 ms: 58 us rms), the outliers left out.
  EXPECT_NEAR(q.residual_rms, 57'700, 6'000);
  EXPECT_GE(q.trimmed, 10);
  EXPECT_EQ(q.points + q.trimmed, 1000);
}

}  // namespace
}  // namespace duet
