#include "duet/time/cut.h"

#include <cmath>

#include <gtest/gtest.h>

namespace duet {
namespace {

FrameRate Rate(const char* s) { return FrameRate::Parse(s).value(); }

TEST(CutTest, SlotsOfAStreamTwiceTheHouseRate) {
  const SlotGrid grid(Rational{60, 1}, Rate("30"));
  EXPECT_EQ(grid.FirstSlot(1000), 2000);
  EXPECT_EQ(grid.SlotAt(1000.0), 2000);
  EXPECT_EQ(grid.SlotAt(1000.24), 2000);  // nearest slot: a quarter of a 60 fps frame late
  EXPECT_EQ(grid.SlotAt(1000.26), 2001);
  EXPECT_EQ(grid.HouseFrameOf(2001), 1000);
  EXPECT_EQ(grid.LogTimeNs(60), 1'000'000'000u);
}

TEST(CutTest, SlotsOfAStreamAtHalfTheHouseRate) {
  // 30 fps depth under a 60 fps house clock: slot k is house frame 2k; a take starting on an
  // odd house frame starts at the next slot.
  const SlotGrid grid(Rational{30, 1}, Rate("60"));
  EXPECT_EQ(grid.FirstSlot(101), 51);
  EXPECT_EQ(grid.FirstSlot(100), 50);
  EXPECT_EQ(grid.HouseFrameOf(51), 102);
  EXPECT_EQ(grid.SlotAt(101.9), 51);
}

TEST(CutTest, SlotsOnDropFrameHouseTime) {
  const SlotGrid grid(Rational{60000, 1001}, Rate("29.97df"));
  EXPECT_EQ(grid.FirstSlot(150), 300);
  EXPECT_EQ(grid.HouseFrameOf(301), 150);
  EXPECT_EQ(grid.LogTimeNs(60), 1'001'000'000u);
}

// One placement for the recorder and the live monitor (issue 30, item 1): a jammed phone's frame
// goes where its own timecode says, within half a second of the fit; anything else at the fit.
TEST(CutTest, PlaceFrameByTimecodeWhereTheStreamCarriesOneThatAgrees) {
  const FrameRate house = FrameRate::Parse("30").value();
  StreamDescriptor phone;
  phone.rate = {60, 1};
  phone.timecode_placed = true;
  CapturedFrame f;
  f.timecode_frame = 2 * 1000 + 1;  // 60 fps frame 2001: house position 1000.5
  const FramePlacement near = PlaceFrame(phone, f, 1003.2, house);
  EXPECT_TRUE(near.by_timecode);
  EXPECT_DOUBLE_EQ(near.position, 1000.5);
  const FramePlacement far = PlaceFrame(phone, f, 1000.5 + 16, house);  // over half a second off
  EXPECT_FALSE(far.by_timecode);
  EXPECT_TRUE(far.timecode_refused);
  EXPECT_DOUBLE_EQ(far.position, 1016.5);
  // The day the fit says it is: a timecode just after midnight, a fit on the next day's count.
  const double day = static_cast<double>(house.frames_per_day());
  EXPECT_DOUBLE_EQ(PlaceFrame(phone, f, day + 1001, house).position, day + 1000.5);
  StreamDescriptor camera = phone;
  camera.timecode_placed = false;
  EXPECT_FALSE(PlaceFrame(camera, f, 1003.2, house).by_timecode);
  CapturedFrame untimed;
  EXPECT_DOUBLE_EQ(PlaceFrame(phone, untimed, 1003.2, house).position, 1003.2);
}

// The one sample <-> house frame conversion (issue 30, item 1), against ExpectedSamples.
TEST(CutTest, HouseFrameOfSampleInvertsExpectedSamples) {
  for (const char* r : {"30", "29.97df", "25", "23.976"}) {
    const FrameRate house = FrameRate::Parse(r).value();
    const int64_t start = 1'000'000;
    for (int64_t frames : {1, 2, 29, 30, 1001, 36000}) {
      const int64_t n = ExpectedSamples(start, start + frames, 48000, house);
      // The take's last sample lies in its last frame; on a whole number of samples a frame the
      // next one starts the frame after (on 29.97 it may still be the last frame's 0.6 sample).
      EXPECT_EQ(HouseFrameOfSample(start, n - 1, 48000, house), start + frames - 1) << r << " " << frames;
      if (house.den() == 1) {
        EXPECT_EQ(HouseFrameOfSample(start, n, 48000, house), start + frames) << r << " " << frames;
      }
    }
    EXPECT_EQ(HouseFrameOfSample(start, 0, 48000, house), start);
  }
}

TEST(CutTest, SlotDecisions) {
  EXPECT_EQ(DecideSlot(9, 10, 10, std::nullopt).action, SlotAction::kBeforeStart);
  EXPECT_EQ(DecideSlot(10, 10, 10, std::nullopt).action, SlotAction::kWrite);
  EXPECT_EQ(DecideSlot(10, 10, 10, std::nullopt).missing, 0);
  const SlotDecision gap = DecideSlot(14, 10, 11, std::nullopt);
  EXPECT_EQ(gap.action, SlotAction::kWrite);
  EXPECT_EQ(gap.missing, 3);
  EXPECT_EQ(DecideSlot(10, 10, 11, std::nullopt).action, SlotAction::kDuplicate);
  EXPECT_EQ(DecideSlot(20, 10, 15, 20).action, SlotAction::kPastStop);
  EXPECT_EQ(DecideSlot(19, 10, 15, 20).action, SlotAction::kWrite);
  // Past the stop wins over everything, even a slot before the start.
  EXPECT_EQ(DecideSlot(5, 10, 10, 5).action, SlotAction::kPastStop);
}

TEST(CutTest, CutSampleIsTheSampleTheFitPutsAtTheTimeRounded) {
  // Sample x at 1e9 + x * 20833.33 ns (48 kHz).
  const LinearMap fit{0, 1e9, 1e9 / 48000};
  EXPECT_EQ(CutSample(fit, 1e9 + 48000.4 * (1e9 / 48000)), 48000);
  EXPECT_EQ(CutSample(fit, 1e9 + 1000.6 * (1e9 / 48000)), 1001);
  EXPECT_EQ(CutSample(fit, 1e9 - 10.6 * (1e9 / 48000)), -11);  // before the fit's origin
  EXPECT_FALSE(CutSample(LinearMap{0, 0, 0}, 2e9).has_value());
}

TEST(CutTest, CutSampleOnLineIsTheFrameBoundaryOnTheInterfaceClock) {
  // Frame 1'080'000 (10:00:00:00 at 30 fps) begins at sample 5000.4; a generator 50 ppm fast
  // against the interface: 1600 * (1 - 50e-6) samples a frame.
  const AudioTimecodeLine line{1'080'000, 5000.4, 1600 * (1 - 50e-6)};
  EXPECT_EQ(CutSampleOnLine(line, 1'080'000), 5000);
  // 300 frames later: 300 * 1599.92 = 479976 samples on.
  EXPECT_EQ(CutSampleOnLine(line, 1'080'300), 484976);
  // and before the line's frame (a cut decided with a newer line).
  EXPECT_EQ(CutSampleOnLine(line, 1'079'999), 3400);
  EXPECT_FALSE(CutSampleOnLine(AudioTimecodeLine{1, 0, 0}, 1).has_value());
}

TEST(CutTest, LineDisagreementIsTheLinesTimeAgainstTheHouseClock) {
  const LinearMap fit{0, 1e9, 1e9 / 48000};  // sample x at 1e9 + x * 20833.33 ns
  const AudioTimecodeLine line{100, 48000, 1600};
  // The house puts frame 100 at 2 s: the line's sample 48000 is at 2 s too.
  EXPECT_NEAR(*LineDisagreementNs(line, fit, 100, 2e9), 0, 1);
  // Frame 130 is one second on by the line; the house clock 3 ms later.
  EXPECT_NEAR(*LineDisagreementNs(line, fit, 130, 3e9 + 3e6), -3e6, 1);
  // Timestamps 5 ms off still take the line for the house's; a generator of its own, a frame
  // off, does not (half a frame at 30 fps: 16.7 ms).
  EXPECT_NEAR(TimecodeLineToleranceNs(Rate("30")), 1e9 / 60, 1);
  EXPECT_NEAR(TimecodeLineToleranceNs(Rate("29.97df")), 0.5e9 * 1001 / 30000, 1);
  EXPECT_LT(std::fabs(*LineDisagreementNs(line, fit, 100, 2e9 + 5e6)), TimecodeLineToleranceNs(Rate("30")));
  EXPECT_GT(std::fabs(*LineDisagreementNs(line, fit, 100, 2e9 + 33.3e6)), TimecodeLineToleranceNs(Rate("30")));
  EXPECT_FALSE(LineDisagreementNs(line, LinearMap{0, 0, 0}, 100, 2e9).has_value());
  EXPECT_FALSE(LineDisagreementNs(AudioTimecodeLine{}, fit, 100, 2e9).has_value());
}

TEST(CutTest, ExpectedSamples) {
  EXPECT_EQ(ExpectedSamples(100, 250, 48000, Rate("30")), 240000);
  // 150 frames of 29.97: 150 * 1001 / 30000 s = 240240 samples.
  EXPECT_EQ(ExpectedSamples(0, 150, 48000, Rate("29.97df")), 240240);
  EXPECT_EQ(ExpectedSamples(10, 10, 48000, Rate("30")), 0);
}

TEST(CutTest, AStreamIsLostOnlyPastTheStopAndAfterTheTimeout) {
  EXPECT_FALSE(StreamLost(std::nullopt, 10'000, 0, 1000));    // no stop yet: wait
  EXPECT_FALSE(StreamLost(20'000.0, 10'000, 0, 1000));        // stop not reached
  EXPECT_FALSE(StreamLost(5'000.0, 10'000, 9'500, 1000));     // silent for 500 ns only
  EXPECT_TRUE(StreamLost(5'000.0, 10'000, 8'000, 1000));
}

}  // namespace
}  // namespace duet
