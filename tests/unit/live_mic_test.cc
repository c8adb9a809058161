// The live-mic decision on synthetic microphones: speech on both, then main dead, clipping, back.

#include "daemon/core/live_mic.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace duet {
namespace {

constexpr int kRate = 48000;

// Interleaved main/backup: a 200 Hz tone at `main_amp` and `backup_amp` of full scale.
std::vector<int32_t> Tone(int64_t n, int64_t at, double main_amp, double backup_amp) {
  std::vector<int32_t> v(static_cast<size_t>(2 * n));
  for (int64_t i = 0; i < n; ++i) {
    const double s = std::sin(2 * M_PI * 200 * static_cast<double>(at + i) / kRate);
    v[static_cast<size_t>(2 * i)] = static_cast<int32_t>(std::clamp(main_amp * s, -1.0, 1.0) * 2147483647.0);
    v[static_cast<size_t>(2 * i + 1)] = static_cast<int32_t>(std::clamp(backup_amp * s, -1.0, 1.0) * 2147483647.0);
  }
  return v;
}

// The switch takes effect where it was decided, half a second into the silence, not back where
// the silence began: what the console showed as LIVE at each moment is what the export takes.
TEST(LiveMicTest, MainMutedSwitchesToBackupOnceTheSilenceHasLasted) {
  LiveMicSelector sel(kRate);
  int64_t at = 0;
  auto feed = [&](double seconds, double main, double backup) {
    const int64_t n = std::llround(seconds * kRate);
    std::vector<LiveMicSwitch> out;
    for (int64_t done = 0; done < n; done += 480) {  // periods, as the writer gets them
      const int64_t k = std::min<int64_t>(480, n - done);
      auto v = Tone(k, at, main, backup);
      auto sw = sel.Feed(v.data(), 2, k, at);
      out.insert(out.end(), sw.begin(), sw.end());
      at += k;
    }
    return out;
  };
  EXPECT_TRUE(feed(2.0, 0.2, 0.1).empty());
  EXPECT_EQ(sel.live(), "main");
  // Main muted at 2.0 s: after 0.5 s of it, backup is live from 2.5 s, and final up to there.
  EXPECT_TRUE(feed(0.4, 0.0, 0.1).empty());
  EXPECT_EQ(sel.settled_before(), 2 * kRate + kRate * 4 / 10);
  auto sw = feed(0.2, 0.0, 0.1);
  ASSERT_EQ(sw.size(), 1u);
  EXPECT_EQ(sw[0].mic, "backup");
  EXPECT_EQ(sw[0].at_sample, 2 * kRate + kRate / 2);
  EXPECT_EQ(sw[0].reason, "main silent");
  // A pause in the speech (both quiet) keeps the backup; main live again for 2 s brings it back.
  EXPECT_TRUE(feed(1.0, 0.0, 0.0).empty());
  EXPECT_EQ(sel.live(), "backup");
  sw = feed(2.5, 0.2, 0.1);
  ASSERT_EQ(sw.size(), 1u);
  EXPECT_EQ(sw[0].mic, "main");
  EXPECT_EQ(sw[0].reason, "main live again");
}

TEST(LiveMicTest, PersistentClippingSwitchesButABriefPeakDoesNot) {
  LiveMicSelector sel(kRate);
  std::vector<int32_t> v = Tone(kRate / 10, 0, 3.0, 0.2);  // 100 ms of main clipping hard
  EXPECT_TRUE(sel.Feed(v.data(), 2, kRate / 10, 0).empty());
  v = Tone(kRate, kRate / 10, 0.2, 0.1);
  EXPECT_TRUE(sel.Feed(v.data(), 2, kRate, kRate / 10).empty());
  v = Tone(kRate, 0, 3.0, 0.2);
  auto sw = sel.Feed(v.data(), 2, kRate, 11 * kRate / 10);
  ASSERT_EQ(sw.size(), 1u);
  EXPECT_EQ(sw[0].reason, "main clipping");
  EXPECT_EQ(sw[0].at_sample, 11 * kRate / 10 + kRate / 2);  // where half a second of it decided
}

TEST(LiveMicTest, BothSilentIsAPauseNotAFault) {
  LiveMicSelector sel(kRate);
  std::vector<int32_t> v(2 * kRate * 3, 0);
  EXPECT_TRUE(sel.Feed(v.data(), 2, 3 * kRate, 0).empty());
  EXPECT_EQ(sel.live(), "main");
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

// The export follows the selector's recorded choice and nothing else (issue 30, item 1): main
// from the start, then each switch; gaps in a file play no part.
TEST(LiveMicPlanTest, TheExportFollowsTheRecordedSwitchesFromMain) {
  const std::vector<MicStretch> none = LiveMicPlan(true, true, {});
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0].mic, "main");
  const std::vector<MicStretch> plan =
      LiveMicPlan(true, true, {{4800, "backup", "main silent"}, {4800 * 3, "main", "main live again"}, {4800 * 3, "main", ""}});
  ASSERT_EQ(plan.size(), 3u);
  EXPECT_EQ(plan[1].from_sample, 4800);
  EXPECT_EQ(plan[1].mic, "backup");
  EXPECT_EQ(plan[2].from_sample, 14400);
  EXPECT_EQ(plan[2].mic, "main");
  const std::vector<MicStretch> at_zero = LiveMicPlan(true, true, {{0, "backup", "main silent"}});
  ASSERT_EQ(at_zero.size(), 1u);
  EXPECT_EQ(at_zero[0].mic, "backup");
  const std::vector<MicStretch> only_backup = LiveMicPlan(false, true, {{100, "main", ""}});
  ASSERT_EQ(only_backup.size(), 1u);
  EXPECT_EQ(only_backup[0].mic, "backup");
  EXPECT_TRUE(LiveMicPlan(false, false, {}).empty());
}

}  // namespace
}  // namespace duet
