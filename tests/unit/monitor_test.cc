// Live monitoring's pure parts: microphone meters on known signals, the fan-out that keeps a
// slow watcher from ever holding up the publisher, and the face previews' pictures.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "daemon/core/fanout.h"
#include "daemon/core/meters.h"
#include "daemon/core/preview_image.h"
#include "sim/burnin.h"

namespace duet {
namespace {

// `n` stereo frames: channel 0 a sine at `dbfs` peak, channel 1 `other` (full-scale int32).
std::vector<int32_t> Sine(int64_t n, double dbfs, int rate = 48000, double hz = 1000, int32_t other = 0,
                          int64_t phase = 0) {
  std::vector<int32_t> out(static_cast<size_t>(2 * n));
  const double amp = std::pow(10.0, dbfs / 20.0) * 2147483647.0;
  for (int64_t i = 0; i < n; ++i) {
    out[static_cast<size_t>(2 * i)] =
        static_cast<int32_t>(std::lround(amp * std::sin(2 * std::numbers::pi * hz * static_cast<double>(i + phase) / rate)));
    out[static_cast<size_t>(2 * i + 1)] = other;
  }
  return out;
}

TEST(MetersTest, ASineAtMinus17DbfsPeakReadsMinus20Rms) {
  // A sine's RMS is 3.01 dB under its peak: -17 dBFS peak is -20 dBFS RMS.
  MeterAccumulator m(48000, {"main", "backup"});
  const auto s = Sine(48000, -16.99);
  const auto windows = m.Feed(s.data(), 2, 48000, 0);
  ASSERT_EQ(windows.size(), 20u);  // 50 ms each
  for (const MeterWindow& w : windows) {
    ASSERT_EQ(w.mics.size(), 2u);
    EXPECT_EQ(w.samples, 2400);
    EXPECT_NEAR(w.mics[0].rms_dbfs, -20.0, 0.5);
    EXPECT_NEAR(w.mics[0].peak_dbfs, -17.0, 0.5);
    EXPECT_EQ(w.mics[0].clips, 0u);
    EXPECT_EQ(w.mics[1].rms_dbfs, kMeterFloorDbfs);
  }
  EXPECT_EQ(windows[1].first_sample, 2400);
}

TEST(MetersTest, WindowsSpanBlocksAndAGapClosesTheOpenOne) {
  MeterAccumulator m(48000, {"main", "backup"});
  const auto a = Sine(1000, -20);
  EXPECT_TRUE(m.Feed(a.data(), 2, 1000, 0).empty());
  const auto b = Sine(1400, -20, 48000, 1000, 0, 1000);
  const auto one = m.Feed(b.data(), 2, 1400, 1000);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].first_sample, 0);
  EXPECT_EQ(one[0].samples, 2400);
  // Samples missing from 2400 to 5000: the window that had begun (none here) closes; the next
  // starts where the data does.
  const auto c = Sine(100, -20);
  EXPECT_TRUE(m.Feed(c.data(), 2, 100, 5000).empty());
  const auto d = Sine(100, -20);
  const auto closed = m.Feed(d.data(), 2, 100, 9000);
  ASSERT_EQ(closed.size(), 1u);
  EXPECT_EQ(closed[0].first_sample, 5000);
  EXPECT_EQ(closed[0].samples, 100);
}

TEST(MetersTest, AClippingBurstIsCountedAndAMutedMainHandsTheLiveFlagToTheBackup) {
  MeterAccumulator m(48000, {"main", "backup"});
  std::vector<int32_t> burst = Sine(2400, -20);
  for (int i = 0; i < 50; ++i) burst[static_cast<size_t>(2 * (100 + i))] = 2147483647;
  auto w = m.Feed(burst.data(), 2, 2400, 0);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].mics[0].clips, 50u);
  EXPECT_NEAR(w[0].mics[0].peak_dbfs, 0.0, 0.01);
  EXPECT_TRUE(w[0].mics[0].live);
  // Main muted while the backup speaks: after the selector's persistence (0.5 s) the backup is live.
  std::vector<int32_t> muted(static_cast<size_t>(2 * 48000));
  const auto backup = Sine(48000, -20);
  for (size_t i = 0; i < 48000; ++i) muted[2 * i + 1] = backup[2 * i];
  const auto later = m.Feed(muted.data(), 2, 48000, 2400);
  ASSERT_FALSE(later.empty());
  EXPECT_FALSE(later.back().mics[0].live);
  EXPECT_TRUE(later.back().mics[1].live);
  EXPECT_EQ(later.back().mics[0].clips, 50u);  // counts since the start
}

TEST(FanOutTest, ASlowSubscriberLosesTheOldestAndIsEndedOthersSeeEverything) {
  ManualClock clock(1'000'000'000);
  FanOut<int> hub(&clock, 2 * kNsPerSecond);
  int notified = 0;
  auto fast = hub.Subscribe(4, [&] { ++notified; });
  auto slow = hub.Subscribe(4);
  std::vector<int> seen;
  for (int i = 0; i < 10; ++i) {
    hub.Publish(i);
    uint64_t dropped = 0;
    while (auto v = fast->Pop(&dropped)) {
      EXPECT_EQ(dropped, 0u);
      seen.push_back(*v);
    }
    clock.Advance(100 * kNsPerMs);
  }
  EXPECT_EQ(seen.size(), 10u);
  EXPECT_EQ(notified, 10);
  EXPECT_EQ(slow->queued(), 4u);
  EXPECT_EQ(slow->dropped(), 6u);
  uint64_t dropped = 0;
  EXPECT_EQ(*slow->Pop(&dropped), 6);  // the oldest kept
  EXPECT_EQ(dropped, 6u);
  // Full for longer than the limit: ended, its queue gone.
  for (int i = 0; i < 40; ++i) {
    hub.Publish(100 + i);
    while (fast->Pop(nullptr)) {
    }
    clock.Advance(100 * kNsPerMs);
  }
  EXPECT_TRUE(slow->ended());
  EXPECT_EQ(slow->queued(), 0u);
  EXPECT_FALSE(fast->ended());
  hub.Unsubscribe(slow);
  EXPECT_EQ(hub.subscribers(), 1u);
}

TEST(FanOutTest, AnEndedSubscriberIsStillToldOfEachPublish) {
  // Whoever serves it may be stuck on a write: it learns of every publish so it can give up.
  ManualClock clock(1'000'000'000);
  FanOut<int> hub(&clock, kNsPerSecond);
  int notified = 0;
  auto slow = hub.Subscribe(1, [&] { ++notified; });
  for (int i = 0; i < 30; ++i) {
    hub.Publish(i);
    clock.Advance(100 * kNsPerMs);
  }
  EXPECT_TRUE(slow->ended());
  EXPECT_EQ(notified, 30);
  EXPECT_EQ(hub.ended_total(), 1u);
}

TEST(PreviewImageTest, FalseColourRunsFromRedNearToBlueFar) {
  uint8_t c[3];
  PreviewEncoder::FalseColour(0, c);
  EXPECT_EQ((std::vector<int>{c[0], c[1], c[2]}), (std::vector<int>{255, 0, 0}));
  PreviewEncoder::FalseColour(0.5, c);
  EXPECT_EQ((std::vector<int>{c[0], c[1], c[2]}), (std::vector<int>{0, 255, 0}));
  PreviewEncoder::FalseColour(1, c);
  EXPECT_EQ((std::vector<int>{c[0], c[1], c[2]}), (std::vector<int>{0, 0, 255}));
  PreviewEncoder::FalseColour(7, c);  // beyond the legend: its far colour
  EXPECT_EQ(c[2], 255);
}

// A 640x480 depth ramp from 500 mm (left) to 1500 mm (right), its left tenth without readings.
std::string DepthRamp() {
  std::string d(640 * 480 * 2, '\0');
  for (int y = 0; y < 480; ++y) {
    for (int x = 64; x < 640; ++x) {
      const auto mm = static_cast<uint16_t>(500 + x * 1000 / 639);
      d[static_cast<size_t>((y * 640 + x) * 2)] = static_cast<char>(mm & 0xff);
      d[static_cast<size_t>((y * 640 + x) * 2 + 1)] = static_cast<char>(mm >> 8);
    }
  }
  return d;
}

TEST(PreviewImageTest, DepthIsDownscaledAndColouredOverItsReadingsWithALegend) {
  PreviewEncoder enc(320);
  PreviewImage p;
  ASSERT_TRUE(enc.Depth(DepthRamp(), 640, 480, &p).ok());
  EXPECT_EQ(p.width, 320);
  EXPECT_EQ(p.height, 240);
  EXPECT_EQ(p.source_width, 640);
  // The readings span 600-1500 mm; the 2nd-98th percentile widened to 50 mm steps.
  EXPECT_EQ(p.legend_min_mm, 600);
  EXPECT_EQ(p.legend_max_mm, 1500);
  int w = 0, h = 0;
  auto grey = sim::DecodeJpegToGrey(p.jpeg, &w, &h);
  ASSERT_TRUE(grey.ok()) << grey.status();
  EXPECT_EQ(w, 320);
  EXPECT_EQ(h, 240);
  // No reading is black; a reading is not.
  EXPECT_LT((*grey)[120 * 320 + 10], 20);
  EXPECT_GT((*grey)[120 * 320 + 200], 60);
  EXPECT_EQ(enc.Depth("short", 640, 480, &p).code(), absl::StatusCode::kInvalidArgument);
}

TEST(PreviewImageTest, AColorFrameIsDecodedSmallerAndKeepsItsBurntInNumbers) {
  std::vector<uint8_t> luma(1280 * 720, 90);
  sim::BurnIn(luma.data(), 1280, 720, 1280, 123456, 98765);
  const std::string jpeg = sim::EncodeGreyJpeg(luma, 1280, 720, 90).value();
  PreviewEncoder enc(320);
  PreviewImage p;
  ASSERT_TRUE(enc.Color("jpeg", jpeg, &p).ok());
  EXPECT_EQ(p.width, 320);
  EXPECT_EQ(p.height, 180);
  int w = 0, h = 0;
  auto small = sim::DecodeJpegToGrey(p.jpeg, &w, &h).value();
  const sim::BurntNumbers n = sim::ReadBurnIn(small.data(), w, w, sim::kBurnBlock * 320.0 / 1280);
  EXPECT_EQ(n.stream_frame, 123456u);
  EXPECT_EQ(n.house_frame, 98765u);
  EXPECT_EQ(enc.Color("yuyv", jpeg, &p).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(enc.Color("jpeg", "not a jpeg", &p).code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace duet
