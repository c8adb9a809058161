// The simulated devices run on whatever clock they are given: here a manual one that only moves
// when the test moves it.

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "daemon/core/house_clock.h"
#include "sim/sim.h"

namespace duet {
namespace {

TEST(SimClockTest, HouseTimecodeFollowsAManualClock) {
  ManualClock clock(5 * kNsPerSecond);
  sim::WorldConfig wc;
  wc.house.rate = FrameRate::Parse("30").value();
  sim::Calm(&wc);  // an exact generator: no drift, no jitter, no outliers
  wc.house.jitter_ms = 0;
  auto world = std::make_shared<sim::SimWorld>(&clock, wc, 108000);  // 01:00:00:00
  HouseClock house(wc.house.rate, &clock);
  auto generator = sim::MakeSimTimecodeGenerator(world);
  house.SetTimestampKind(generator->info().timestamps);
  ASSERT_TRUE(generator->Start(&house).ok());
  EXPECT_EQ(house.lock(), LockState::kNoSignal);
  // Two seconds of simulated time, in frame-sized steps, however long that takes for real.
  for (int i = 0; i < 60; ++i) {
    clock.Advance(kNsPerSecond / 30);
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(house.lock(), LockState::kLocked);
  const double now_frame = house.FrameAt(clock.Now()).value();
  // Exactly on the simulated timeline (which starts at the next millisecond).
  EXPECT_NEAR(now_frame, world->HouseFrameAtTrueTime(static_cast<double>(clock.Now())), 1e-6);
  EXPECT_NEAR(now_frame, 108060, 0.05);
  EXPECT_NEAR(house.drift_ppm(), 0, 0.1);
  generator->Stop();
  // Stopped: the clock moves on, timecode does not come; the house clock runs on its fit.
  clock.Advance(2 * kNsPerSecond);
  EXPECT_EQ(house.lock(), LockState::kFreeRunning);
}

}  // namespace
}  // namespace duet
