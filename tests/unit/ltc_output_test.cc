// LtcOutputPlanner against a simulated sound card and house clock: the card's sample clock runs
// 60 ppm fast, the house generator 20 ppm slow, delay readings jitter by 50 us.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "duet/drivers/timecode_parsers.h"

namespace duet {
namespace {

struct Rig {
  FrameRate house = FrameRate::Parse("30").value();
  double sample_ns = 1e9 / (48000 * (1 + 60e-6));      // the card plays sample s at s * sample_ns
  double frame_ns = 1e9 / 30 / (1 - 20e-6);            // house frame f starts at t0 + f * frame_ns
  double t0 = 3e9;
  int64_t first_frame = 30 * 3600;                      // 01:00:00:00 at t0
  int64_t jump_at_frame = -1, jump_by = 0;              // a re-jammed generator
  std::optional<double> MonoOf(double f) const {
    double k = f - static_cast<double>(first_frame);
    if (jump_at_frame >= 0 && f >= static_cast<double>(jump_at_frame + jump_by)) k -= static_cast<double>(jump_by);
    return t0 + k * frame_ns;
  }
  std::optional<double> FrameAt(double t) const {
    double f = static_cast<double>(first_frame) + (t - t0) / frame_ns;
    if (jump_at_frame >= 0 && f >= static_cast<double>(jump_at_frame)) f += static_cast<double>(jump_by);
    return f;
  }
};

struct Played {
  int64_t frame;
  int64_t start;  // output sample of its first bit
};

// The device's loop (drivers/timecode/ltc_output.cc) without the PCM: frames of 1600 samples,
// a 100 ms buffer.
std::vector<Played> PlayOut(const Rig& rig, LtcOutputPlanner* planner, int frames) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> noise(-50e3, 50e3);
  const int64_t delay = 4800;
  int64_t written = 0, pending = 0;
  bool started = false;
  std::vector<Played> out;
  const auto mono_of = [&](double f) { return rig.MonoOf(f); };
  const auto frame_at = [&](double t) { return rig.FrameAt(t); };
  while (static_cast<int>(out.size()) < frames) {
    const double now = rig.t0 - 0.5e9 + static_cast<double>(written - delay) * rig.sample_ns + noise(rng);
    planner->ObservePlayback(written, delay, static_cast<int64_t>(now));
    const auto plan = planner->Next(written + pending, mono_of, frame_at);
    if (!plan) {
      written += pending + 480;
      pending = 0;
      continue;
    }
    if (plan->rejam || !started) {
      written += pending + plan->hold;
      started = true;
    } else {
      written += pending + plan->hold;
    }
    out.push_back({plan->frame, written});
    pending = 1600;
  }
  return out;
}

// Where house frame f really starts in output samples.
double TrueStart(const Rig& rig, int64_t f) {
  return (*rig.MonoOf(static_cast<double>(f)) - (rig.t0 - 0.5e9)) / rig.sample_ns;
}

TEST(LtcOutputPlannerTest, FramesLandOnTheHouseClockThroughDrift) {
  Rig rig;
  LtcOutputPlanner planner(48000, rig.house);
  const auto played = PlayOut(rig, &planner, 1800);  // a minute
  ASSERT_EQ(played.size(), 1800u);
  double worst = 0;
  for (size_t i = 1; i < played.size(); ++i) {
    EXPECT_EQ(played[i].frame, played[i - 1].frame + 1) << i;
    if (i >= 30) worst = std::max(worst, std::abs(static_cast<double>(played[i].start) - TrueStart(rig, played[i].frame)));
  }
  // 80 ppm between card and generator is 3.8 samples a second to make up.
  EXPECT_LE(worst, 4.0);
  EXPECT_GT(planner.stats().nudges, 100);
  EXPECT_LT(planner.stats().nudges, 400);  // not a nudge every frame
  EXPECT_EQ(planner.stats().rejams, 0);
  std::printf("worst LTC output boundary after the first second: %.2f samples; %lld nudges in a minute\n", worst,
              static_cast<long long>(planner.stats().nudges));
}

TEST(LtcOutputPlannerTest, AJumpOfTheHouseClockRejams) {
  Rig rig;
  rig.jump_at_frame = rig.first_frame + 300;  // ten seconds in, the generator jumps 100 frames on
  rig.jump_by = 100;
  LtcOutputPlanner planner(48000, rig.house);
  const auto played = PlayOut(rig, &planner, 900);
  EXPECT_EQ(planner.stats().rejams, 1);
  bool saw_jump = false;
  for (size_t i = 1; i < played.size(); ++i) {
    if (played[i].frame != played[i - 1].frame + 1) {
      EXPECT_FALSE(saw_jump);
      saw_jump = true;
      EXPECT_NEAR(static_cast<double>(played[i].frame - played[i - 1].frame), 101, 1);
    }
  }
  EXPECT_TRUE(saw_jump);
}

TEST(LtcOutputPlannerTest, NothingIsPlannedWithoutAHouseFit) {
  LtcOutputPlanner planner(48000, FrameRate::Parse("25").value());
  for (int i = 0; i < 20; ++i) planner.ObservePlayback(i * 480, 4800, 1'000'000'000 + i * 10'000'000);
  const auto none = [](double) { return std::optional<double>(); };
  EXPECT_FALSE(planner.Next(9600, none, none).has_value());
}

}  // namespace
}  // namespace duet
