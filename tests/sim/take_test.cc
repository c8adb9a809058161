// The whole studio on simulated devices, recording real takes into real files.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>

#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "foxglove/CompressedImage.pb.h"
#include "sim/burnin.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

StudioConfig TestConfig(const std::string& root) {
  StudioConfig c = DefaultStudioConfig();
  c.root = root;
  c.world.seed = 7;
  c.world.clap_period_frames = 120;  // a clap every 4 s at house frame 15 mod 120
  c.world.clap_phase_frames = 15;
  for (auto& r : c.rigs) {
    r.audio_drift_ppm = 50;
    r.frame_jitter_ms = 3;
    r.audio_jitter_ms = 0.25;
  }
  c.mocap.packet_jitter_ms = 3;
  return c;
}

const StreamRecord* Find(const TakeManifest& m, const std::string& name) {
  for (const StreamRecord& s : m.streams) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

int64_t PeakIndex(const std::vector<int32_t>& s, size_t from, size_t to) {
  int64_t best = static_cast<int64_t>(from);
  for (size_t i = from; i < to && i < s.size(); ++i) {
    if (std::abs(static_cast<int64_t>(s[i])) > std::abs(static_cast<int64_t>(s[static_cast<size_t>(best)]))) {
      best = static_cast<int64_t>(i);
    }
  }
  return best;
}

class SimTakeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto studio = BuildStudio(TestConfig(dir_.path()), SystemClock::Get());
    ASSERT_TRUE(studio.ok()) << studio.status();
    studio_ = std::move(*studio);
    ASSERT_TRUE(studio_->Start().ok());
    // Let the fits gather a few seconds of history, as a studio that has been running would.
    for (int i = 0; i < 100 && studio_->house().lock() != LockState::kLocked; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::this_thread::sleep_for(std::chrono::seconds(3));
  }
  void TearDown() override {
    if (studio_) studio_->Shutdown();
  }

  testing::TempDir dir_;
  std::unique_ptr<Studio> studio_;
};

TEST_F(SimTakeTest, FiveSecondTakeIsFrameExactOnEveryStream) {
  ASSERT_TRUE(studio_->Arm({.slate = "exact"}).ok());
  // Start on the frame just before a clap (claps fall on house frames 15 mod 120).
  const double now = *studio_->house().FrameAt(SystemClock::Get()->Now());
  int64_t start = static_cast<int64_t>(std::ceil(now + 15));
  start += ((0 - start) % 120 + 120) % 120;  // start % 120 == 0, so a clap at start + 15
  const std::string label = Timecode::FromFrames(start, FrameRate()).value().ToString();
  auto started = studio_->StartTake(label, 0);
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(*started->start_frame, start);
  ASSERT_TRUE(studio_->StopTake({.after_seconds = 5.0}).ok());
  auto done = studio_->WaitForTake(started->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;

  auto m = ReadManifest(done->path).value();
  EXPECT_EQ(m.start_frame, start);
  EXPECT_EQ(m.stop_frame, start + 150);
  for (const std::string actor : {"A", "B"}) {
    const StreamRecord* color = Find(m, actor + "/color");
    const StreamRecord* depth = Find(m, actor + "/depth");
    ASSERT_NE(color, nullptr);
    ASSERT_NE(depth, nullptr);
    EXPECT_EQ(color->count, 300) << actor;
    EXPECT_EQ(depth->count, 150) << actor;
    EXPECT_TRUE(color->gaps.empty());
    EXPECT_EQ(color->first_frame_timecode, label);
    EXPECT_EQ(depth->first_frame_timecode, label);
    for (const std::string mic : {"main", "backup"}) {
      const StreamRecord* a = Find(m, actor + "/mic/" + mic);
      ASSERT_NE(a, nullptr);
      EXPECT_NEAR(a->count, 240012, 1) << actor << " " << mic;  // 240000 * (1 + 50e-6)
      EXPECT_NEAR(a->clock_fit.fitted_rate_hz, 48000 * (1 + 50e-6), 0.05);
      auto wav = ReadWavSummary(done->path + "/" + a->file).value();
      EXPECT_EQ(wav.frames, a->count);
      EXPECT_EQ(wav.time_reference, start * 48000 / 30);  // the start timecode in samples
      EXPECT_EQ(a->first_frame_timecode, label);
    }
    // The conformed export: exactly the take's house duration, clap on its true house time.
    WavSummary es;
    auto exported = ReadWavSamples(done->path + "/export/" + actor + ".wav", &es).value();
    EXPECT_EQ(es.frames, 240000);
    const int64_t clap = PeakIndex(exported, 20000, 28000);
    EXPECT_NEAR(clap, 24000, 1) << actor;  // house frame start + 15 = 0.5 s into the take

    // Burnt-in numbers of the first and last color frames.
    auto map = MappedFile::Open(done->path + "/" + color->file).value();
    auto scan = mcap::Scan(map.view()).value();
    ASSERT_EQ(scan.messages.size(), 300u);
    for (size_t i : {size_t{0}, size_t{299}}) {
      foxglove::CompressedImage img;
      ASSERT_TRUE(img.ParseFromArray(scan.messages[i].data.data(), static_cast<int>(scan.messages[i].data.size())));
      int w = 0, h = 0;
      auto luma = sim::DecodeJpegToGrey(img.data(), &w, &h).value();
      const sim::BurntNumbers burnt = sim::ReadBurnIn(luma.data(), w, w);
      EXPECT_EQ(img.stream_frame(), start * 2 + static_cast<int64_t>(i));
      EXPECT_EQ(img.house_frame(), start + static_cast<int64_t>(i) / 2);
      // What the camera burnt into the picture: the frame's own number and house frame.
      EXPECT_EQ(burnt.stream_frame, static_cast<uint32_t>(start * 2 + static_cast<int64_t>(i)));
      EXPECT_EQ(burnt.house_frame, static_cast<uint32_t>(start + static_cast<int64_t>(i) / 2));
    }
  }
  const StreamRecord* mocap = Find(m, "mocap");
  ASSERT_NE(mocap, nullptr);
  EXPECT_EQ(mocap->count, 600);
  EXPECT_EQ(mocap->first_frame_timecode, label);

  if (std::getenv("DUET_TEST_DUMP")) std::cout << ManifestToJson(m) << std::endl;
  auto report = VerifyBundle(done->path).value();
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
}

}  // namespace
}  // namespace duet
