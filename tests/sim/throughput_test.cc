// Capture under load: a studio at a common depth camera's full mode records every frame, and a
// disk too slow for depth costs depth alone, never audio or mocap.
//
// Heavy on both cores, so ctest runs these alone (RUN_SERIAL).

#include <gtest/gtest.h>

#include <chrono>
#include <iostream>

#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

int64_t Drops(const StreamRecord& s) {
  int64_t n = 0;
  for (const auto& [cause, count] : s.drops) n += count;
  return n;
}

struct Recorded {
  TakeManifest m;
  std::string path;
};

// Records a take of `seconds` and returns its manifest; how long the take took from its stop
// frame to complete goes to `stop_to_complete_s`.
Recorded RecordTake(Studio* studio, const std::string& slate, double seconds, double* stop_to_complete_s) {
  EXPECT_TRUE(studio->Arm({.slate = slate}).ok());
  auto started = studio->StartTake(std::nullopt, 300);
  EXPECT_TRUE(started.ok()) << started.status();
  if (!started.ok()) return {};
  auto stopping = studio->StopTake({.after_seconds = seconds});
  EXPECT_TRUE(stopping.ok()) << stopping.status();
  auto done = studio->WaitForTake(started->id, 120000);
  EXPECT_TRUE(done.ok());
  if (!done.ok()) return {};
  EXPECT_EQ(done->state, TakeState::kComplete) << done->failure;
  const auto stop_ns = studio->house().MonoOfFrame(static_cast<double>(*stopping->stop_frame));
  if (stop_ns && stop_to_complete_s != nullptr) {
    *stop_to_complete_s = static_cast<double>(SystemClock::Get()->Now() - static_cast<MonoNs>(*stop_ns)) / 1e9;
  }
  return {ReadManifest(done->path).value(), done->path};
}

StudioConfig HeavyDepthConfig(const std::string& root) {
  StudioConfig c = DefaultStudioConfig();
  c.root = root;
  for (ActorConfig& a : c.actors) {
    a.depth.width = 1280;
    a.depth.height = 720;
    a.depth.rate = Rational{30, 1};
  }
  return c;
}

TEST(ThroughputTest, TwoRigsAt1280x720DepthRecordEveryFrame) {
  testing::TempDir dir;
  auto studio = testing::StartLockedStudio(HeavyDepthConfig(dir.path()), 2.0);
  ASSERT_NE(studio, nullptr);
  for (int take = 0; take < 2; ++take) {
    double stop_to_complete = 0;
    const Recorded r = RecordTake(studio.get(), "heavy", 10.0, &stop_to_complete);
    const TakeManifest& m = r.m;
    std::cout << "take " << m.id << ": complete " << stop_to_complete << " s after its stop frame\n";
    ASSERT_EQ(m.state, "complete");
    for (const ExportRecord& e : m.exports) {
      if (e.file.ends_with(".wav")) EXPECT_EQ(e.count, 480000) << e.file;
    }
    for (const StreamRecord& s : m.streams) {
      EXPECT_EQ(Drops(s), 0) << s.name;
      EXPECT_TRUE(s.gaps.empty()) << s.name << ": " << s.gaps.size() << " gaps, the first "
                                  << (s.gaps.empty() ? "" : s.gaps[0].cause);
      if (s.kind == "audio") {
        // Native samples follow the interface's drifting clock (+85 and -70 ppm, the house +35):
        // within 200 ppm of the nominal count. export/ is conformed to it exactly.
        EXPECT_NEAR(static_cast<double>(s.count), static_cast<double>(s.expected_count), s.expected_count * 2e-4) << s.name;
      } else {
        EXPECT_EQ(s.count, s.expected_count) << s.name;
      }
      if (s.kind == "depth") {
        EXPECT_EQ(s.count, 300) << s.name;
        EXPECT_EQ(s.compression, "zstd");
        // 1280 x 720 x 2 bytes a frame before compression; the sim's noisy depth compresses
        // about 1.45-fold (3 bits of noise in 16).
        EXPECT_GT(s.stored_bytes, 0);
        EXPECT_LT(s.stored_bytes, 300LL * 1280 * 720 * 2 * 8 / 10);
      }
    }
    auto report = VerifyBundle(r.path);
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_TRUE(report->ok) << (report->problems.empty() ? "" : report->problems[0]);
  }
  studio->Shutdown();
}

TEST(ThroughputTest, ADiskTooSlowForDepthCostsDepthAlone) {
  testing::TempDir dir;
  StudioConfig c = HeavyDepthConfig(dir.path());
  // Depth uncompressed (about 110 MB/s for both rigs) onto a 30 MB/s "disk".
  c.options.compression.depth = mcap::Compression::kNone;
  c.options.write_rate_bytes_s = 30e6;
  auto studio = testing::StartLockedStudio(c, 2.0);
  ASSERT_NE(studio, nullptr);
  const Recorded r = RecordTake(studio.get(), "flood", 8.0, nullptr);
  const TakeManifest& m = r.m;
  ASSERT_EQ(m.state, "complete");
  int64_t depth_drops = 0;
  for (const StreamRecord& s : m.streams) {
    if (s.kind == "depth") {
      depth_drops += Drops(s);
      // Every lost frame is in a gap with its cause, and what is written is consistent.
      int64_t in_gaps = 0;
      for (const GapRecord& g : s.gaps) in_gaps += g.count;
      EXPECT_EQ(s.count + in_gaps, s.expected_count) << s.name;
    } else if (s.kind == "audio" || s.kind == "mocap") {
      EXPECT_EQ(Drops(s), 0) << s.name;
      for (const GapRecord& g : s.gaps) ADD_FAILURE() << s.name << ": gap of " << g.count << " at " << g.at << " (" << g.cause << ")";
      if (s.kind == "mocap") EXPECT_EQ(s.count, s.expected_count) << s.name;
    }
  }
  EXPECT_GT(depth_drops, 0) << "the disk kept up: the test no longer floods depth";
  auto report = VerifyBundle(r.path);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->ok) << (report->problems.empty() ? "" : report->problems[0]);
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
