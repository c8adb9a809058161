// CounterAnchor: a device counter carried across its source's restarts (duet/base/counter_anchor.h).

#include "duet/time/counter_anchor.h"

#include <gtest/gtest.h>

namespace duet {
namespace {

constexpr double kPeriodNs = 1e9 / 30;

MonoNs At(int64_t frame) { return static_cast<MonoNs>(1'000'000'000 + frame * kPeriodNs); }

TEST(CounterAnchorTest, RawCountsAreTheIndexUntilARestart) {
  CounterAnchor a(kPeriodNs);
  EXPECT_EQ(a.Place(7, At(0), 1), 7);
  EXPECT_EQ(a.Place(8, At(1), 1), 8);
  EXPECT_EQ(a.base(), 0);
}

TEST(CounterAnchorTest, ARestartIsPlacedOnTheOldCounterByItsTime) {
  CounterAnchor a(kPeriodNs);
  for (int64_t f = 0; f < 10; ++f) EXPECT_EQ(a.Place(100 + f, At(f), 1), 100 + f);
  // The node is re-opened; it counts from 0 again, five frame times after the next one was due.
  a.Restart();
  EXPECT_EQ(a.Place(0, At(15), 1), 115);
  EXPECT_EQ(a.Place(1, At(16), 1), 116);
  EXPECT_EQ(a.base(), 115);
}

TEST(CounterAnchorTest, AnEarlyStampNeverMovesTheCounterBack) {
  CounterAnchor a(1e9 / 48000);  // samples at 48 kHz, periods of 480
  const MonoNs t0 = 5'000'000'000;
  EXPECT_EQ(a.Place(0, t0, 480), 0);
  a.Restart();
  // Stamped before the previous period's end: placed right after it, not over it.
  EXPECT_EQ(a.Place(0, t0 + 5'000'000, 480), 480);
}

}  // namespace
}  // namespace duet
