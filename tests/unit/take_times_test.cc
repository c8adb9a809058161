// The one rule for take times (daemon/core/take_times.h) and take numbers (daemon/core/take.h):
// the findings of the commands issue that the rule itself decides.

#include "daemon/core/take_times.h"

#include <gtest/gtest.h>

#include "daemon/core/take.h"

namespace duet {
namespace {

TakeTimeLimits Limits30() {
  TakeTimeLimits l;
  l.rate = FrameRate::Parse("30").value();
  return l;
}

constexpr int64_t kHour = 30 * 3600;

// Finding 1: a stop at the take's own start timecode is refused, not a stop a day later.
TEST(TakeTimesTest, Finding1AStopAtTheStartIsRefused) {
  const TakeTimeLimits l = Limits30();
  const int64_t start = 21 * kHour + 21 * 60 * 30;  // 21:21:00:00
  StopSpec at_start;
  at_start.at_label = "21:21:00:00";
  auto r = ResolveStopFrame(at_start, start, std::nullopt, start + 90.0, l);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("not after the take's start 21:21:00:00"), std::string::npos) << r.status();
  StopSpec before = at_start;
  before.at_label = "21:20:59:29";
  EXPECT_EQ(ResolveStopFrame(before, start, std::nullopt, start + 90.0, l).status().code(), absl::StatusCode::kInvalidArgument);
  StopSpec next = at_start;
  next.at_label = "21:21:00:01";
  auto one = ResolveStopFrame(next, start, std::nullopt, start + 0.5, l);
  ASSERT_TRUE(one.ok()) << one.status();
  EXPECT_EQ(one->frame, start + 1);
}

// Finding 2: --after 0, -1, NaN and words are refused by the parser duetctl uses and by the rule.
TEST(TakeTimesTest, Finding2AfterMustBePositive) {
  for (const char* bad : {"0", "-1", "0s", "-0.5", "0f", "-3f", "nan", "inf", "", "s", "f", "1.5f", "5 s", "five", "1e400"}) {
    EXPECT_FALSE(ParseStopAfter(bad).ok()) << "'" << bad << "'";
  }
  auto secs = ParseStopAfter("2.5s");
  ASSERT_TRUE(secs.ok());
  EXPECT_DOUBLE_EQ(*secs->seconds, 2.5);
  auto plain = ParseStopAfter("5");
  ASSERT_TRUE(plain.ok());
  EXPECT_DOUBLE_EQ(*plain->seconds, 5);
  auto frames = ParseStopAfter("150f");
  ASSERT_TRUE(frames.ok());
  EXPECT_EQ(*frames->frames, 150);
  const TakeTimeLimits l = Limits30();
  for (double s : {0.0, -1.0, -1e9}) {
    StopSpec spec;
    spec.after.seconds = s;
    EXPECT_EQ(ResolveStopFrame(spec, 1000, std::nullopt, 1001.0, l).status().code(), absl::StatusCode::kInvalidArgument) << s;
  }
  StopSpec zero_frames;
  zero_frames.after.frames = 0;
  EXPECT_FALSE(ResolveStopFrame(zero_frames, 1000, std::nullopt, 1001.0, l).ok());
  StopSpec tiny;  // a positive duration shorter than a frame still stops after the start
  tiny.after.seconds = 0.001;
  EXPECT_EQ(ResolveStopFrame(tiny, 1000, std::nullopt, 1000.2, l)->frame, 1001);
  StopSpec f;
  f.after.frames = 150;
  EXPECT_EQ(ResolveStopFrame(f, 1000, std::nullopt, 1001.0, l)->frame, 1150);
}

// Finding 3: a stop beyond max_take_s is refused naming the limit; a second stop may only be
// earlier.
TEST(TakeTimesTest, Finding3AFarStopIsRefusedAndASecondStopOnlyEarlier) {
  TakeTimeLimits l = Limits30();
  const int64_t start = 21 * kHour + 21 * 60 * 30;  // 21:21
  StopSpec far;
  far.at_label = "00:00:01:00";  // 2 h 39 min ahead: inside 4 h
  EXPECT_TRUE(ResolveStopFrame(far, start, std::nullopt, start + 30.0, l).ok());
  l.max_take_s = 3600;  // a studio that keeps takes under an hour
  auto r = ResolveStopFrame(far, start, std::nullopt, start + 30.0, l);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("max_take_s 1 h"), std::string::npos) << r.status();
  l.max_take_s = kDefaultMaxTakeS;
  StopSpec long_after;
  long_after.after.seconds = 4 * 3600 + 1;
  auto a = ResolveStopFrame(long_after, start, std::nullopt, start + 30.0, l);
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.status().message().find("max_take_s 4 h"), std::string::npos) << a.status();
  StopSpec way_ahead;  // 5 h ahead resolves to the label nearest now: refused as beyond the limit
  way_ahead.at_label = "02:21:00:00";
  EXPECT_FALSE(ResolveStopFrame(way_ahead, start, std::nullopt, start + 30.0, l).ok());

  StopSpec later;
  later.after.seconds = 20;
  auto second = ResolveStopFrame(later, start, start + 300, start + 30.0, l);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  StopSpec earlier;
  earlier.after.seconds = 5;
  EXPECT_EQ(ResolveStopFrame(earlier, start, start + 300, start + 30.0, l)->frame, start + 150);
  StopSpec now;
  now.now = true;
  auto upon = ResolveStopFrame(now, start, start + 40, start + 60.0, l);
  ASSERT_TRUE(upon.ok());
  EXPECT_TRUE(upon->unchanged);
  EXPECT_EQ(upon->frame, start + 40);
  StopSpec two;
  two.now = true;
  two.after.seconds = 3;
  EXPECT_EQ(ResolveStopFrame(two, start, std::nullopt, start + 30.0, l).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(TakeTimesTest, StartLabelsAroundMidnightAndTheLimitAhead) {
  const TakeTimeLimits l = Limits30();
  const double now = 30 * 86400 - 30.0;  // 23:59:59:00
  auto tomorrow = ResolveStartFrame(std::string("00:00:01:00"), 0, now, l);
  ASSERT_TRUE(tomorrow.ok());
  EXPECT_EQ(*tomorrow, 30 * 86400 + 30);
  auto far = ResolveStartFrame(std::string("00:11:00:00"), 0, now, l);
  ASSERT_FALSE(far.ok());
  EXPECT_NE(far.status().message().find("10 min ahead"), std::string::npos) << far.status();
  EXPECT_EQ(*ResolveStartFrame(std::nullopt, 500, 100.2, l), 116);
}

// Finding 5: take numbers run to 9999, and the id check accepts what arm makes.
TEST(TakeNumbersTest, Finding5TheThousandthTakeKeepsWorking) {
  EXPECT_EQ(TakeFolderName("num", 7), "num_007");
  EXPECT_EQ(TakeFolderName("num", 1000), "num_1000");
  EXPECT_EQ(TakeNumberOfFolder("num_999", "num"), 999);
  EXPECT_EQ(TakeNumberOfFolder("num_1000", "num"), 1000);
  EXPECT_EQ(TakeNumberOfFolder("num_9999", "num"), 9999);
  EXPECT_FALSE(TakeNumberOfFolder("num_0007", "num"));
  EXPECT_FALSE(TakeNumberOfFolder("num_10000", "num"));
  EXPECT_FALSE(TakeNumberOfFolder("num_000", "num"));
  EXPECT_FALSE(TakeNumberOfFolder("numb_001", "num"));
  EXPECT_FALSE(TakeNumberOfFolder("num_001_copy", "num"));
  EXPECT_TRUE(ValidateTakeId("2026-12-23/num_1000").ok());
  EXPECT_TRUE(ValidateTakeId("2026-12-23/scene 4_012").ok());
  EXPECT_FALSE(ValidateTakeId("2026-12-23/num_10000").ok());
  EXPECT_FALSE(ValidateTakeId("2026-12-23/../x_001").ok());
  EXPECT_FALSE(ValidateTakeId("2026-12-23/num_12").ok());
  EXPECT_FALSE(ValidateTakeId("num_001").ok());
}

}  // namespace
}  // namespace duet
