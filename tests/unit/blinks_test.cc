#include "generator/features/blinks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace duet::features {
namespace {

// The sim's eyelids (sim/sim.cc): a 150 ms half-sine every `period_s`, open (0) in between,
// sampled at 30 fps from `phase_s`.
std::vector<float> PeriodicBlinks(double seconds, double period_s, double phase_s) {
  std::vector<float> w;
  for (int t = 0; t < static_cast<int>(seconds * 30); ++t) {
    const double in = std::fmod(t / 30.0 + phase_s, period_s);
    w.push_back(in < 0.15 ? static_cast<float>(std::sin(std::numbers::pi * in / 0.15)) : 0.0f);
  }
  return w;
}

double RatePerMinute(const std::vector<float>& w) {
  return static_cast<double>(FindBlinks(w).size()) / (static_cast<double>(w.size()) / 30 / 60);
}

TEST(BlinksTest, FindBlinksCountsEachClosureOnceWithHysteresis) {
  // A closed eye that wavers about 0.5 is one blink; reopening below 0.3 arms the next.
  const std::vector<float> w = {0, 0.2f, 0.6f, 0.45f, 0.55f, 0.4f, 0.2f, 0.7f, 0.1f, 0.51f};
  EXPECT_EQ(FindBlinks(w), (std::vector<int64_t>{2, 7, 9}));
  EXPECT_TRUE(FindBlinks(std::vector<float>(100, 0.4f)).empty());
}

TEST(BlinksTest, FitsThePeriodShapeAndOpenLevelOfPeriodicBlinks) {
  // Two actors 40 s each, both eyes, out of phase: every interval is 3.7 s.
  std::vector<std::vector<float>> tracks;
  for (double phase : {0.0, 1.3}) {
    for (int eye = 0; eye < 2; ++eye) tracks.push_back(PeriodicBlinks(40, 3.7, phase));
  }
  const BlinkModel m = FitBlinks(tracks, 30);
  ASSERT_FALSE(m.empty());
  for (double v : m.intervals_s) EXPECT_NEAR(v, 3.7, 1.5 / 30) << "within a frame's rounding";
  EXPECT_NEAR(m.per_minute(), 60 / 3.7, 0.2);
  EXPECT_EQ(m.open_ceiling, 0.0f) << "the eyes are fully open between blinks";
  // The shape: closed (near 1) within two frames of its rise, open again a third of a second on.
  const float peak = *std::max_element(m.shape.begin(), m.shape.end());
  EXPECT_GT(peak, 0.8f);
  EXPECT_GT(m.shape[static_cast<size_t>(m.onset)], 0.5f);
  EXPECT_LT(m.shape[static_cast<size_t>(m.onset - 1)], 0.5f);
  EXPECT_EQ(m.shape.back(), 0.0f);
  // Round trip through the checkpoint's JSON.
  const BlinkModel back = BlinkModel::FromJson(m.ToJson()).value();
  EXPECT_EQ(back.intervals_s, m.intervals_s);
  EXPECT_EQ(back.shape, m.shape);
  EXPECT_EQ(back.onset, m.onset);
}

TEST(BlinksTest, TooFewBlinksGiveNoModelAndABadOneIsAnError) {
  EXPECT_TRUE(FitBlinks({std::vector<float>(300, 0.0f)}, 30).empty());
  EXPECT_TRUE(FitBlinks({PeriodicBlinks(3, 3.7, 0.5)}, 30).empty()) << "one blink: no interval";
  nlohmann::json j = FitBlinks({PeriodicBlinks(20, 3.7, 0.5)}, 30).ToJson();
  j["intervals_s"].push_back(-1.0);
  EXPECT_FALSE(BlinkModel::FromJson(j).ok());
  EXPECT_FALSE(BlinkModel::FromJson(nlohmann::json{{"fps", 30}}).ok());
}

TEST(BlinksTest, DrawnBlinksKeepTheDatasRateAndTheNetworksEyelidsBetweenThem) {
  // Data with irregular intervals: 2, 3 and 7 s in turn (mean 4 s: 15 a minute).
  std::vector<float> track(static_cast<size_t>(30 * 600), 0.1f);
  const std::vector<float> one = PeriodicBlinks(0.4, 100, 0);
  const double cycle[] = {2, 3, 7};
  size_t k = 0;
  for (double t = 1; t < 590; t += cycle[k++ % 3]) {
    for (size_t i = 0; i < one.size(); ++i) track[static_cast<size_t>(t * 30) + i] = std::max(0.1f, one[i]);
  }
  const BlinkModel m = FitBlinks({track}, 30);
  ASSERT_FALSE(m.empty());
  EXPECT_NEAR(m.per_minute(), 15, 0.2);
  EXPECT_NEAR(m.open_ceiling, 0.1f, 1e-6);
  // The network's eyelids: a slow wave of 0 to 0.2 with a spike to 0.9 (a regressed "blink").
  std::vector<float> generated(static_cast<size_t>(30 * 1200));
  for (size_t t = 0; t < generated.size(); ++t) generated[t] = 0.1f + 0.1f * static_cast<float>(std::sin(t * 0.01));
  generated[500] = 0.9f;
  std::mt19937_64 rng(3);
  const std::vector<int64_t> onsets = DrawBlinkOnsets(m, static_cast<int64_t>(generated.size()), rng);
  const std::vector<float> out = WithBlinks(m, generated, onsets);
  ASSERT_EQ(out.size(), generated.size());
  // 20 minutes at 15 a minute, with the intervals' spread: within 10 %.
  EXPECT_NEAR(RatePerMinute(out), 15, 1.5);
  EXPECT_EQ(FindBlinks(out).size(), onsets.size()) << "every drawn onset is one blink, nothing else is";
  // Between blinks: the network's eyelids, held under the data's open level.
  std::vector<bool> near(out.size(), false);
  for (int64_t o : onsets) {
    for (int64_t t = o - m.onset; t < o - m.onset + static_cast<int64_t>(m.shape.size()); ++t) {
      if (t >= 0 && t < static_cast<int64_t>(out.size())) near[static_cast<size_t>(t)] = true;
    }
  }
  for (size_t t = 0; t < out.size(); ++t) {
    if (!near[t]) {
      ASSERT_EQ(out[t], std::min(generated[t], m.open_ceiling)) << t;
    }
  }
  // Another seed, other onsets; the same seed, the same.
  std::mt19937_64 again(3), other(4);
  EXPECT_EQ(DrawBlinkOnsets(m, 3000, again), std::vector<int64_t>(onsets.begin(), std::find_if(onsets.begin(), onsets.end(), [](int64_t o) { return o >= 3000; })));
  EXPECT_NE(DrawBlinkOnsets(m, 3000, other), DrawBlinkOnsets(m, 3000, again));
}

TEST(BlinksTest, TheFirstBlinkFallsAnywhereInItsInterval) {
  // Periodic 3.7 s data: over many seeds the first onset spreads evenly over [0, 3.7 s).
  const BlinkModel m = FitBlinks({PeriodicBlinks(60, 3.7, 0)}, 30);
  ASSERT_FALSE(m.empty());
  int early = 0, late = 0;
  for (uint64_t seed = 0; seed < 400; ++seed) {
    std::mt19937_64 rng(seed);
    const std::vector<int64_t> o = DrawBlinkOnsets(m, 300, rng);
    ASSERT_FALSE(o.empty());
    ASSERT_LT(o[0], 111 + 1);
    (o[0] < 55 ? early : late)++;
  }
  EXPECT_NEAR(early, 200, 40);
  EXPECT_NEAR(late, 200, 40);
}

}  // namespace
}  // namespace duet::features
