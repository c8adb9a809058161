#include "duet/base/timecode.h"

#include <gtest/gtest.h>

namespace duet {
namespace {

FrameRate Rate(const char* s) { return FrameRate::Parse(s).value(); }

struct Known {
  const char* rate;
  const char* label;
  int64_t frames;
};

// Reference values worked from SMPTE 12M's counting rule (reference/protocols.md 5.1).
const Known kKnown[] = {
    {"29.97df", "00:00:00;00", 0},        {"29.97df", "00:00:59;29", 1799},
    {"29.97df", "00:01:00;02", 1800},     {"29.97df", "00:01:59;29", 3597},
    {"29.97df", "00:02:00;02", 3598},     {"29.97df", "00:09:59;29", 17981},
    {"29.97df", "00:10:00;00", 17982},    {"29.97df", "00:10:00;01", 17983},
    {"29.97df", "00:11:00;02", 17982 + 1800},
    {"29.97df", "01:00:00;00", 107892},   {"29.97df", "23:59:59;29", 2589407},
    {"59.94df", "00:01:00;04", 3600},     {"59.94df", "00:10:00;00", 35964},
    {"59.94df", "01:00:00;00", 215784},
    {"29.97ndf", "01:00:00:00", 108000},  {"30", "01:00:00:00", 108000},
    {"25", "00:00:01:00", 25},            {"24", "10:00:00:00", 864000},
    {"23.976", "00:00:10:12", 252},       {"60", "00:00:01:59", 119},
    {"50", "23:59:59:49", 4319999},
};

TEST(TimecodeTest, KnownLabelsMapToKnownFrameCounts) {
  for (const Known& k : kKnown) {
    auto tc = Timecode::Parse(k.label, Rate(k.rate));
    ASSERT_TRUE(tc.ok()) << k.label << " " << tc.status();
    EXPECT_EQ(tc->frames(), k.frames) << k.label << " @ " << k.rate;
    auto back = Timecode::FromFrames(k.frames, Rate(k.rate));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back->ToString(), k.label) << k.frames << " @ " << k.rate;
  }
}

TEST(TimecodeTest, EveryFrameOfADropFrameDayRoundTrips) {
  for (const char* r : {"29.97df", "59.94df"}) {
    const FrameRate rate = Rate(r);
    for (int64_t f = 0; f < rate.frames_per_day(); f += 7) {
      auto tc = Timecode::FromFrames(f, rate).value();
      auto parsed = Timecode::Parse(tc.ToString(), rate);
      ASSERT_TRUE(parsed.ok()) << tc.ToString();
      ASSERT_EQ(parsed->frames(), f) << tc.ToString();
    }
  }
}

TEST(TimecodeTest, FramesPerDay) {
  EXPECT_EQ(Rate("29.97df").frames_per_day(), 2589408);
  EXPECT_EQ(Rate("30").frames_per_day(), 2592000);
  EXPECT_EQ(Rate("59.94df").frames_per_day(), 5178816);
}

TEST(TimecodeTest, RejectsBadLabels) {
  const FrameRate r30 = Rate("30");
  for (const char* bad : {"25:61:00:00", "24:00:00:00", "00:60:00:00", "00:00:60:00",
                          "00:00:00:30", "0:00:00:00", "aa:bb:cc:dd", "00-00-00-00", ""}) {
    EXPECT_EQ(Timecode::Parse(bad, r30).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  // Labels that drop-frame counting skips.
  EXPECT_FALSE(Timecode::Parse("00:01:00;00", Rate("29.97df")).ok());
  EXPECT_FALSE(Timecode::Parse("00:01:00;01", Rate("29.97df")).ok());
  EXPECT_TRUE(Timecode::Parse("00:10:00;00", Rate("29.97df")).ok());
  EXPECT_FALSE(Timecode::Parse("00:02:00;03", Rate("59.94df")).ok());
  EXPECT_FALSE(Timecode::FromFrames(-1, r30).ok());
  EXPECT_FALSE(Timecode::FromFrames(r30.frames_per_day(), r30).ok());
}

TEST(TimecodeTest, RatesAreExactRationals) {
  EXPECT_EQ(Rate("29.97").num(), 30000);
  EXPECT_EQ(Rate("29.97").den(), 1001);
  EXPECT_EQ(Rate("30000/1001").den(), 1001);
  EXPECT_TRUE(Rate("29.97df").drop_frame());
  EXPECT_FALSE(FrameRate::Parse("23.976df").ok());  // not defined by SMPTE 12M
  EXPECT_FALSE(FrameRate::Parse("30df").ok());
  EXPECT_FALSE(FrameRate::Parse("31").ok());
  // One hour of 29.97 NDF labels is 3603.6 s of real time.
  EXPECT_EQ(Rate("29.97").FramesToNs(108000), 3603'600'000'000);
  // 29.97 DF one hour is 3599.9964 s.
  EXPECT_EQ(Rate("29.97df").FramesToNs(107892), 3599'996'400'000);
}

TEST(TimecodeTest, SamplesSinceMidnightIsTheBwfTimeReference) {
  auto tc = Timecode::Parse("01:00:00:00", Rate("30")).value();
  EXPECT_EQ(tc.SamplesSinceMidnight(48000), int64_t{3600} * 48000);
  auto df = Timecode::Parse("01:00:00;00", Rate("29.97df")).value();
  EXPECT_EQ(df.SamplesSinceMidnight(48000), 172799827);  // floor(107892 * 1001 * 48000 / 30000)
}

TEST(TimecodeTest, AddFramesWrapsAtMidnight) {
  const FrameRate r = Rate("25");
  auto tc = Timecode::Parse("23:59:59:24", r).value().AddFrames(1);
  EXPECT_EQ(tc.ToString(), "00:00:00:00");
  EXPECT_EQ(tc.AddFrames(-1).ToString(), "23:59:59:24");
}

TEST(TimecodeTest, FrameCountsRunOnPastMidnight) {
  const FrameRate r = FrameRate::Parse("30").value();
  const int64_t day = r.frames_per_day();
  EXPECT_EQ(Timecode::OfFrameCount(day + 60, r).ToString(), "00:00:02:00");
  EXPECT_EQ(Timecode::OfFrameCount(day - 30, r).ToString(), "23:59:59:00");
  EXPECT_EQ(Timecode::OfFrameCount(-30, r).ToString(), "23:59:59:00");
  // 00:00:01:00 said at 23:59:59:00 means a second later, not a day earlier; and the other way.
  EXPECT_EQ(Timecode::NearestFrameCount(30, static_cast<double>(day - 30), r), day + 30);
  EXPECT_EQ(Timecode::NearestFrameCount(day - 30, static_cast<double>(day + 15), r), day - 30);
  EXPECT_EQ(Timecode::NearestFrameCount(1000, 990.5, r), 1000);
  EXPECT_EQ(Timecode::NearestFrameCount(1000, 990.5 + 3.0 * static_cast<double>(day), r), 1000 + 3 * day);
}

}  // namespace
}  // namespace duet
