// The house clock against a hostile timecode source: jitter, outliers, spoofed frames, loss,
// relock and a re-jammed generator, with and without a take holding the line.

#include <gtest/gtest.h>

#include <random>

#include "daemon/core/house_clock.h"
#include "duet/time/timeline.h"

namespace duet {
namespace {

constexpr int64_t kFrameNs = 33'333'333;  // 30 fps

class HouseClockTest : public ::testing::Test {
 protected:
  HouseClockTest() : clock_(100 * kNsPerSecond), house_(FrameRate::Parse("30").value(), &clock_) {}

  // Frames [from, from + n) on the true line t = base + k * frame, each arriving on time.
  void Feed(int64_t from, int n, MonoNs base, int64_t jitter_ns = 0) {
    for (int i = 0; i < n; ++i) {
      const int64_t f = from + i;
      const MonoNs t = base + (f - from) * kFrameNs;
      clock_.Set(std::max(clock_.Now(), t));
      house_.PushTimecode(f, t + (jitter_ns ? static_cast<int64_t>(rng_() % jitter_ns) : 0));
    }
  }

  ManualClock clock_;
  HouseClock house_;
  std::mt19937 rng_{7};
  uint64_t cursor_ = 0;
};

TEST_F(HouseClockTest, LocksFreeRunsOnLossAndRelocks) {
  EXPECT_EQ(house_.lock(), LockState::kNoSignal);
  Feed(1000, 10, clock_.Now());
  EXPECT_EQ(house_.lock(), LockState::kAcquiring);
  const MonoNs base = clock_.Now() + kFrameNs;
  Feed(1010, 50, base, 250'000);
  EXPECT_EQ(house_.lock(), LockState::kLocked);
  auto events = house_.Poll(&cursor_);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, HouseClockEvent::Type::kLocked);
  // Pulled: a second of silence. The clock runs on its fit, and says so.
  clock_.Advance(kNsPerSecond);
  EXPECT_EQ(house_.lock(), LockState::kFreeRunning);
  const double predicted = house_.FrameAt(clock_.Now()).value();
  EXPECT_NEAR(predicted, 1089, 0.2);
  events = house_.Poll(&cursor_);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, HouseClockEvent::Type::kFreeRunning);
  // Back on the same line: locked again, an event, no discontinuity.
  Feed(1091, 10, base + 81 * kFrameNs);
  EXPECT_EQ(house_.lock(), LockState::kLocked);
  events = house_.Poll(&cursor_);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, HouseClockEvent::Type::kLocked);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 0);
}

TEST_F(HouseClockTest, OneBackwardOrSpoofedFrameNeitherResetsNorBends) {
  const MonoNs base = clock_.Now();
  Feed(5000, 90, base, 250'000);
  const double slope = house_.fit_record().slope_ns;
  const double at = house_.MonoOfFrame(5200).value();
  // A frame label from the past, one from the future, and one 20 ms late: all rejected.
  house_.PushTimecode(4000, base + 90 * kFrameNs);
  house_.PushTimecode(9000, base + 91 * kFrameNs);
  house_.PushTimecode(5092, base + 92 * kFrameNs + 20'000'000);
  Feed(5093, 30, base + 93 * kFrameNs, 250'000);
  EXPECT_EQ(house_.stats().timeline.outliers, 3);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 0);
  EXPECT_EQ(house_.lock(), LockState::kLocked);
  EXPECT_NEAR(house_.MonoOfFrame(5200).value(), at, 300'000);  // within the jitter
  EXPECT_NEAR(house_.fit_record().slope_ns, slope, slope * 1e-4);
}

TEST_F(HouseClockTest, LateDeliveryIsNoJumpButAnEarlyReadingIsAnOutlier) {
  const MonoNs base = clock_.Now();
  Feed(5000, 60, base);
  // A stalled audio graph: ten readings 8 ms late, then on time again.
  for (int i = 0; i < 10; ++i) house_.PushTimecode(5060 + i, base + (60 + i) * kFrameNs + 8'000'000);
  Feed(5070, 10, base + 70 * kFrameNs);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 0);
  EXPECT_EQ(house_.stats().timeline.outliers, 0);
  EXPECT_NEAR(house_.FrameAt(base + 80 * kFrameNs).value(), 5080, 1e-3);  // the lower envelope
  // A reading 5 ms early cannot be a latency: rejected.
  house_.PushTimecode(5080, base + 80 * kFrameNs - 5'000'000);
  EXPECT_EQ(house_.stats().timeline.outliers, 1);
}

TEST_F(HouseClockTest, AJumpDuringATakeIsHeldUntilTheTakeEnds) {
  const MonoNs base = clock_.Now();
  Feed(5000, 60, base);
  (void)house_.Poll(&cursor_);
  house_.SetHold(true);
  const double before = house_.FrameAt(base + 70 * kFrameNs).value();
  // The generator is re-jammed to frame 200000 mid-take.
  Feed(200000, 30, base + 60 * kFrameNs);
  EXPECT_EQ(house_.lock(), LockState::kFreeRunning);
  EXPECT_NEAR(house_.FrameAt(base + 70 * kFrameNs).value(), before, 1e-6);  // the take's line stands
  auto events = house_.Poll(&cursor_);
  ASSERT_GE(events.size(), 1u);
  EXPECT_EQ(events[0].type, HouseClockEvent::Type::kJumpHeld);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 0);
  // The take ends: the jump applies, counted, and the clock is locked on the new line.
  house_.SetHold(false);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 1);
  Feed(200030, 30, base + 90 * kFrameNs);
  EXPECT_EQ(house_.lock(), LockState::kLocked);
  EXPECT_NEAR(house_.FrameAt(base + 100 * kFrameNs).value(), 200040, 0.01);
  events = house_.Poll(&cursor_);
  bool discontinuity = false;
  for (const auto& e : events) discontinuity |= e.type == HouseClockEvent::Type::kDiscontinuity;
  EXPECT_TRUE(discontinuity);
}

TEST_F(HouseClockTest, AJumpOutsideATakeRelocksAtOnce) {
  const MonoNs base = clock_.Now();
  Feed(5000, 60, base);
  Feed(100, 10, base + 60 * kFrameNs);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 1);
  EXPECT_NEAR(house_.FrameAt(base + 69 * kFrameNs).value(), 109, 0.01);
}

// A source whose labels wrap at midnight (MTC, HID send 00:00:00:00 after 23:59:59:29): the
// house frame count runs on, with no jump and no outlier.
TEST_F(HouseClockTest, LabelsThatWrapAtMidnightKeepCounting) {
  const int64_t day = FrameRate::Parse("30").value().frames_per_day();
  const MonoNs base = clock_.Now();
  Feed(day - 60, 60, base);
  for (int64_t k = 0; k < 60; ++k) {
    const MonoNs t = base + (60 + k) * kFrameNs;
    clock_.Set(t);
    house_.PushTimecode(k, t);  // the label as the device sends it
  }
  EXPECT_EQ(house_.lock(), LockState::kLocked);
  EXPECT_EQ(house_.stats().timeline.discontinuities, 0);
  EXPECT_EQ(house_.stats().timeline.outliers, 0);
  EXPECT_NEAR(*house_.FrameAt(base + 119 * kFrameNs), static_cast<double>(day + 59), 1e-6);
}

TEST(TimelineTrackerTest, SkipsTheFirstPointsAfterLockAndAfterReset) {
  TimelineOptions o;
  o.nominal_slope = 10;
  o.tolerance = 2;
  o.skip_after_lock = 1;
  TimelineTracker t(o);
  EXPECT_EQ(t.Add(0, -500), TimelineVerdict::kSkipped);  // libltc's negative first offset
  EXPECT_EQ(t.Add(1, 10), TimelineVerdict::kAccepted);
  EXPECT_EQ(t.Add(2, 20), TimelineVerdict::kAccepted);
  EXPECT_EQ(t.Add(3, 45), TimelineVerdict::kOutlier);
  EXPECT_EQ(t.Add(4, 41), TimelineVerdict::kAccepted);
  t.Reset();
  EXPECT_EQ(t.Add(5, 50), TimelineVerdict::kSkipped);
  EXPECT_EQ(t.stats().skipped, 2);
  EXPECT_EQ(t.stats().outliers, 1);
}

// A 120 Hz receiver kept off the CPU for 60 ms, then handed the waiting frames in a burst:
// arrival times late by 60, 52, 43 ... ms, each agreeing with the one before. With the
// arrival streams' late_confirm that is no jump, and the line stays on the true one.
TEST(TimelineTrackerTest, AStalledReadersBurstIsNoJumpForArrivalTimes) {
  const double period = 1e9 / 120;
  auto run = [&](int late_confirm) {
    TimelineOptions o;
    o.nominal_slope = period;
    o.tolerance = 20e6;
    o.confirm = 5;
    o.late_confirm = late_confirm;
    o.method = FitMethod::kLowerEnvelope;
    TimelineTracker t(o);
    int64_t x = 0;
    for (; x < 240; ++x) t.Add(x, static_cast<int64_t>(x * period + 2e6 + (x % 7) * 1e5));
    const double stall_end = x * period + 60e6;  // the next 8 frames arrive together after this
    for (int k = 0; k < 8; ++k, ++x) t.Add(x, static_cast<int64_t>(stall_end + k * 1e5));
    for (; x < 480; ++x) t.Add(x, static_cast<int64_t>(x * period + 2e6 + (x % 7) * 1e5));
    return std::make_pair(t.stats().discontinuities, t.map()->Map(480.0) - (480 * period + 2e6));
  };
  const auto [relocks_default, error_default] = run(-1);
  EXPECT_GE(relocks_default, 1);  // confirm=5 alone takes the burst for a jump
  const auto [relocks, error_ns] = run(120);
  EXPECT_EQ(relocks, 0);
  EXPECT_LT(std::abs(error_ns), 1e6);
}

}  // namespace
}  // namespace duet
