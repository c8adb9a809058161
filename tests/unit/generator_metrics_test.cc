// The model card's metrics on cases whose answers are known in closed form.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "generator/torch/metrics.h"

namespace duet::gen::metrics {
namespace {

using motion::Vec3;

TEST(MetricsTest, FrechetIsZeroForOneSetAndTheClosedFormForTwoGaussians) {
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0, 1);
  Rows a;
  for (int i = 0; i < 500; ++i) a.push_back({n(rng), 2 * n(rng), n(rng) + 3});
  EXPECT_NEAR(Frechet(a, a), 0, 1e-9);
  // Sets whose sample means and covariances are exact: per axis {m - s, m + s} (variance 2 s^2
  // with n - 1), crossed so that the axes are uncorrelated. Diagonal covariances: the distance is
  // |mu_a - mu_b|^2 + sum (sd_a - sd_b)^2.
  auto grid = [](Vec3 m, Vec3 s) {
    Rows r;
    for (int i = 0; i < 8; ++i) r.push_back({m[0] + ((i & 1) ? s[0] : -s[0]), m[1] + ((i & 2) ? s[1] : -s[1]), m[2] + ((i & 4) ? s[2] : -s[2])});
    return r;
  };
  const Vec3 ma{0, 1, 2}, sa{1, 2, 3}, mb{3, 1, -2}, sb{2, 2, 1};
  // Sample variance of the eight points per axis: 8 s^2 / 7.
  double want = 0;
  for (size_t k = 0; k < 3; ++k) want += (ma[k] - mb[k]) * (ma[k] - mb[k]) + 8.0 / 7 * (sa[k] - sb[k]) * (sa[k] - sb[k]);
  EXPECT_NEAR(Frechet(grid(ma, sa), grid(mb, sb)), want, 1e-9);
  // One dimension by hand: {-1, 1} (mean 0, variance 2) and {2, 6} (mean 4, variance 8):
  // 16 + (sqrt 2 - sqrt 8)^2 = 18.
  EXPECT_NEAR(Frechet({{-1}, {1}}, {{2}, {6}}), 18, 1e-9);
}

TEST(MetricsTest, DiversityOfTwoPointsIsTheirDistanceAndSamplesOfOneInputAreCompared) {
  EXPECT_NEAR(Diversity({{0, 0}, {3, 4}}, 4000), 2.5, 0.15);  // half the pairs pick one point twice
  EXPECT_EQ(Diversity({{1, 1}, {1, 1}, {1, 1}}), 0);
  // Two inputs: samples 0 and 2 apart frame by frame in the first, identical in the second.
  const std::vector<std::vector<Rows>> samples = {{{{0}, {0}}, {{2}, {2}}}, {{{5}, {6}}, {{5}, {6}}}};
  EXPECT_NEAR(PerInputDiversity(samples), 1.0, 1e-12);
  EXPECT_EQ(PerInputDiversity({{{{1}}}}), 0);  // one sample: nothing to compare
}

TEST(MetricsTest, SynchronyOfALaggedSineIsTheCosineOfTheLag) {
  // A speech envelope as a sine of 60 frames; motion the same sine `lag` frames later. Over whole
  // periods the correlation is cos(2 pi lag / 60), and box smoothing changes neither phase.
  for (int lag : {0, 10, 15, 30}) {
    std::vector<double> speech, motion;
    for (int t = 0; t < 600; ++t) {
      speech.push_back(std::sin(2 * std::numbers::pi * t / 60));
      motion.push_back(std::sin(2 * std::numbers::pi * (t - lag) / 60));
    }
    EXPECT_NEAR(SmoothedPearson(speech, motion, 7), std::cos(2 * std::numbers::pi * lag / 60), 0.02) << lag;
  }
}

TEST(MetricsTest, FootSkatingIsAFootSlidingOnTheFloor) {
  std::vector<std::vector<Vec3>> sliding, planted, lifted;
  for (int t = 0; t < 90; ++t) {
    const double x = 100.0 * t / 30;  // 1 m/s
    sliding.push_back({{x, 0, 0}});
    planted.push_back({{0, 0, 0}});
    lifted.push_back({{x, t == 0 ? 0.0 : 20.0, 0}});  // moving, but 20 cm up
  }
  EXPECT_NEAR(FootSkate(sliding), 1.0, 1e-12);
  EXPECT_EQ(FootSkate(planted), 0);
  EXPECT_EQ(FootSkate(lifted), 0);
}

TEST(MetricsTest, GroundTravelCountsWalkingAndNotSway) {
  std::vector<Vec3> walk, sway;
  for (int t = 0; t <= 1800; ++t) {
    walk.push_back({100.0 * t / 30, 93, 0});                                          // 1 m/s for a minute
    sway.push_back({3 * std::sin(2 * std::numbers::pi * t / 30), 93, 2 * std::cos(2 * std::numbers::pi * t / 30)});  // 1 Hz
  }
  EXPECT_NEAR(GroundTravelPerMinute(walk), 60, 1.2);  // the moving averages shorten the ends by a second
  EXPECT_LT(GroundTravelPerMinute(sway), 0.05);
}

TEST(MetricsTest, ActionAgreementReadsTheLabelsOffTheHips) {
  std::vector<Vec3> hips;
  std::vector<motion::Action> asked;
  for (int t = 0; t < 90; ++t) {
    hips.push_back({t < 60 ? 0.0 : 100.0 * (t - 60) / 30, t < 30 ? 93.0 : t < 60 ? 45.0 : 93.0, 0});  // stand, sit, walk at 1 m/s
    asked.push_back(t < 30 ? motion::Action::kStand : t < 60 ? motion::Action::kSit : motion::Action::kWalk);
  }
  const double agree = ActionAgreement(hips, asked);
  EXPECT_GT(agree, 0.85);  // the ends of the walk, measured over +-0.25 s, read as standing
  std::vector<motion::Action> all_sit(90, motion::Action::kSit);
  EXPECT_NEAR(ActionAgreement(hips, all_sit), 30.0 / 90, 1e-12);
}

TEST(MetricsTest, StandDriftIsTheFarthestAStandingStretchGetsFromItsStart) {
  std::vector<Vec3> hips;
  std::vector<bool> standing;
  for (int t = 0; t < 120; ++t) {
    hips.push_back({t < 60 ? 0.5 * t : 1000.0, 93, 0});  // drifts 29.5 cm over the first stretch
    standing.push_back(t < 60 || t >= 70);               // a second stretch of 50 frames, still
  }
  EXPECT_NEAR(StandDrift(hips, standing), (0.295 + 0) / 2, 1e-12);
  EXPECT_EQ(StandDrift(hips, std::vector<bool>(120, false)), 0);
}

TEST(MetricsTest, HipHeightsAgainstTruthAndStandingHeight) {
  const std::vector<Vec3> hips = {{0, 90, 0}, {0, 100, 0}, {0, 70, 0}}, truth = {{5, 92, 0}, {0, 92, 0}, {0, 92, 0}};
  EXPECT_NEAR(HipHeightError(hips, truth), (2 + 8 + 22) / 3.0, 1e-12);
  EXPECT_NEAR(StandHipDeviation(hips, {true, true, false}, 92), 8, 1e-12);
  EXPECT_EQ(StandHipDeviation(hips, {false, false, false}, 92), 0);
}

TEST(MetricsTest, BlinksAreCountedOncePerClosingWithHysteresis) {
  std::vector<double> w(1800, 0.05);  // a minute, eyes open
  for (int b = 0; b < 12; ++b) {      // twelve blinks, each with a noisy closed phase
    const int at = 100 + b * 140;
    for (int k = 0; k < 6; ++k) w[static_cast<size_t>(at + k)] = k % 2 ? 0.45 : 0.9;
  }
  EXPECT_NEAR(BlinksPerMinute(w), 12, 1e-9);
  EXPECT_EQ(BlinksPerMinute(std::vector<double>(900, 0.1)), 0);
}

}  // namespace
}  // namespace duet::gen::metrics
