// The whole studio on simulated devices, recording real takes into real files.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <thread>

#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "duet/motion/studio_skeleton.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/RawImage.pb.h"
#include "duet/motion/bvh.h"
#include "absl/strings/str_split.h"
#include "duet/base/arkit.h"
#include "sim/burnin.h"
#include "sim/sim.h"
#include "sim/sim_backends.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

struct HouseCase {
  const char* rate;       // house timecode rate
  double house_ppm;       // house generator drift against true time
  Rational color, depth, mocap;
};

void PrintTo(const HouseCase& h, std::ostream* os) {
  *os << "house " << h.rate << " drift " << h.house_ppm << " ppm";
}

StudioConfig TestConfig(const std::string& root, const HouseCase& h) {
  StudioConfig c = DefaultStudioConfig();
  c.root = root;
  c.house_rate = FrameRate::Parse(h.rate).value();
  sim::WorldConfig& world = sim::SettingsIn(c.families).world;
  world.seed = 7;
  world.house.drift_ppm = h.house_ppm;
  world.clap_period_frames = 120;  // a clap every 120 house frames, at frame 15 mod 120
  world.clap_phase_frames = 15;
  // Otherwise the hostile defaults: drifting audio clocks (+85 and -70 ppm), latency, two-sided
  // jitter with outliers, counters that start anywhere, wrap and restart.
  for (ActorConfig& a : c.actors) {
    a.color.rate = h.color;
    a.depth.rate = h.depth;
  }
  c.mocap_rate = h.mocap;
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

class SimTakeTest : public ::testing::TestWithParam<HouseCase> {
 protected:
  void SetUp() override {
    // A few seconds of clock-fit history, as on a studio that has been running.
    studio_ = testing::StartLockedStudio(TestConfig(dir_.path(), GetParam()), 3.0, &world_);
    ASSERT_NE(studio_, nullptr);
  }
  void TearDown() override {
    if (studio_) studio_->Shutdown();
  }

  testing::TempDir dir_;
  std::shared_ptr<sim::SimWorld> world_;
  std::unique_ptr<Studio> studio_;
};

TEST_P(SimTakeTest, FiveSecondTakeIsFrameExactOnEveryStream) {
  const HouseCase& h = GetParam();
  const FrameRate house = FrameRate::Parse(h.rate).value();
  ASSERT_TRUE(studio_->Arm({.slate = "exact"}).ok());
  // Start on the frame just before a clap (claps fall on house frames 15 mod 120).
  const double now = *studio_->house().FrameAt(SystemClock::Get()->Now());
  int64_t start = static_cast<int64_t>(std::ceil(now + 15));
  start += ((0 - start) % 120 + 120) % 120;  // start % 120 == 0, so a clap at start + 15
  const std::string label = Timecode::FromFrames(start, house).value().ToString();
  auto started = studio_->StartTake(label, 0);
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(*started->start_frame, start);
  ASSERT_TRUE(studio_->StopTake({.after_seconds = 5.0}).ok());
  auto done = studio_->WaitForTake(started->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;

  auto m = ReadManifest(done->path).value();
  EXPECT_EQ(m.start_frame, start);
  EXPECT_EQ(m.stop_frame, start + 150);  // round(5 s * 30) or round(5 s * 29.97)
  // House [start, stop) in true seconds, and the samples each drifting device takes in it.
  const double take_s = 150.0 * house.den() / house.num() / (1 + h.house_ppm * 1e-6);
  const StudioConfig config = TestConfig(dir_.path(), h);
  const int64_t export_samples = 150 * 48000 * house.den() / house.num();
  const int64_t color_ratio = h.color.num * house.den() / (h.color.den * house.num());
  const int64_t mocap_ratio = h.mocap.num * house.den() / (h.mocap.den * house.num());
  for (int actor_index = 0; actor_index < 2; ++actor_index) {
    const std::string actor = actor_index == 0 ? "A" : "B";
    const double ppm = sim::SettingsIn(config.families).actors[static_cast<size_t>(actor_index)].audio_drift_ppm;
    const double device_samples = take_s * 48000 * (1 + ppm * 1e-6);
    const StreamRecord* color = Find(m, actor + "/color");
    const StreamRecord* depth = Find(m, actor + "/depth");
    ASSERT_NE(color, nullptr);
    ASSERT_NE(depth, nullptr);
    EXPECT_EQ(color->count, 150 * color_ratio) << actor;
    EXPECT_EQ(depth->count, 150) << actor;
    EXPECT_TRUE(color->gaps.empty());
    EXPECT_EQ(color->first_frame_timecode, label);
    EXPECT_EQ(depth->first_frame_timecode, label);
    for (const std::string mic : {"main", "backup"}) {
      const StreamRecord* a = Find(m, actor + "/mic/" + mic);
      ASSERT_NE(a, nullptr);
      // 240000 * (1 + 85e-6) = 240020.4 on an exact 30 fps house clock
      // Within one sample (the expectation is not an integer: allow its rounding error).
      EXPECT_NEAR(static_cast<double>(a->count), device_samples, 1.0 + 1e-6) << actor << " " << mic;
      // Eight seconds of periods stamped with +-0.1 ms of jitter and outliers give the device's
      // rate to a few ppm; the cut needs the line's position, which is far better.
      EXPECT_NEAR(a->clock_fit.fitted_rate_hz, 48000 * (1 + ppm * 1e-6), 0.25) << actor;
      // The microphones run through the ALSA backend, whose hardware timestamps are latched
      // after the samples they count: fitted as arrivals.
      EXPECT_EQ(a->clock_fit.method, "lower_envelope");
      auto wav = ReadWavSummary(done->path + "/" + a->file).value();
      EXPECT_EQ(wav.frames, a->count);
      // The start timecode in samples since midnight.
      EXPECT_EQ(wav.time_reference, start * 48000 * house.den() / house.num());
      EXPECT_EQ(a->first_frame_timecode, label);
    }
    // The conformed export: exactly the take's house duration, clap on its true house time.
    WavSummary es;
    auto exported = ReadWavSamples(done->path + "/export/" + actor + ".wav", &es).value();
    EXPECT_EQ(es.frames, export_samples);
    // The clap is on house frame start + 15: 15 frames of house time into the export.
    const int64_t clap_at = 15 * 48000 * house.den() / house.num();
    const int64_t clap = PeakIndex(exported, static_cast<size_t>(clap_at - 4000), static_cast<size_t>(clap_at + 4000));
    EXPECT_NEAR(clap, clap_at, 1) << actor;

    // Burnt-in numbers of every color frame.
    auto map = MappedFile::Open(done->path + "/" + color->file).value();
    auto scan = mcap::Scan(map.view()).value();
    ASSERT_EQ(scan.messages.size(), static_cast<size_t>(150 * color_ratio));
    for (size_t i = 0; i < scan.messages.size(); ++i) {
      foxglove::CompressedImage img;
      ASSERT_TRUE(img.ParseFromArray(scan.messages[i].data.data(), static_cast<int>(scan.messages[i].data.size())));
      int w = 0, h = 0;
      auto luma = sim::DecodeJpegToGrey(img.data(), &w, &h).value();
      const sim::BurntNumbers burnt = sim::ReadBurnIn(luma.data(), w, w);
      EXPECT_EQ(img.stream_frame(), start * color_ratio + static_cast<int64_t>(i));
      EXPECT_EQ(img.house_frame(), start + static_cast<int64_t>(i) / color_ratio);
      // What the camera burnt into the picture: the frame's own number and house frame.
      EXPECT_EQ(burnt.stream_frame, static_cast<uint32_t>(start * color_ratio + static_cast<int64_t>(i)));
      EXPECT_EQ(burnt.house_frame, static_cast<uint32_t>(start + static_cast<int64_t>(i) / color_ratio));
    }
    // The frame index every depth frame carries in its first two pixels (depth runs at the
    // house rate in every case here).
    auto depth_map = MappedFile::Open(done->path + "/" + depth->file).value();
    auto depth_scan = mcap::Scan(depth_map.view()).value();
    ASSERT_EQ(depth_scan.messages.size(), 150u);
    for (size_t i = 0; i < depth_scan.messages.size(); ++i) {
      foxglove::RawImage img;
      ASSERT_TRUE(img.ParseFromArray(depth_scan.messages[i].data.data(), static_cast<int>(depth_scan.messages[i].data.size())));
      ASSERT_GE(img.data().size(), 4u);
      const auto* px = reinterpret_cast<const uint8_t*>(img.data().data());
      const uint32_t k = static_cast<uint32_t>(px[0] | px[1] << 8 | px[2] << 16 | px[3] << 24);
      EXPECT_EQ(k, static_cast<uint32_t>(start + static_cast<int64_t>(i))) << actor << " depth message " << i;
    }
  }
  const StreamRecord* mocap = Find(m, "mocap");
  ASSERT_NE(mocap, nullptr);
  EXPECT_EQ(mocap->count, 150 * mocap_ratio);
  EXPECT_EQ(mocap->first_frame_timecode, label);

  if (std::getenv("DUET_TEST_DUMP")) std::cout << ManifestToJson(m) << std::endl;
  // export/<actor>.bvh gives back the joint angles the simulated actors really had on every
  // house frame, through Vicon datagrams, the MCAP file and the skeleton.
  for (int a = 0; a < 2; ++a) {
    const std::string actor = a == 0 ? "A" : "B";
    auto bvh = motion::ReadBvhFile(done->path + "/export/" + actor + ".bvh");
    ASSERT_TRUE(bvh.ok()) << bvh.status();
    ASSERT_EQ(bvh->frames.size(), 150u);
    EXPECT_NEAR(bvh->frame_time, static_cast<double>(house.den()) / static_cast<double>(house.num()), 1e-9);
    double worst_deg = 0, worst_cm = 0;
    for (int64_t k = 0; k < 150; k += 7) {
      const motion::Pose truth = sim::ActorPose(*world_, a, sim::kActorPitchHz[a],
                                                world_->TrueTimeOfHouseFrame(static_cast<double>(start + k)));
      const motion::Pose got = motion::PoseFromFrame(bvh->skeleton, bvh->frames[static_cast<size_t>(k)]);
      for (size_t j = 0; j < truth.rotation.size(); ++j) {
        const motion::Vec3 d = motion::LogMap(motion::Transpose(truth.rotation[j]) * got.rotation[j]);
        worst_deg = std::max(worst_deg, std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * 180 / M_PI);
      }
      for (int c = 0; c < 3; ++c) worst_cm = std::max(worst_cm, std::abs(truth.translation[0][static_cast<size_t>(c)] - got.translation[0][static_cast<size_t>(c)]));
    }
    EXPECT_LT(worst_deg, 1e-3) << actor;
    EXPECT_LT(worst_cm, 1e-3) << actor;
  }
  // Face weights: recorded at the color rate, exported per house frame in the Live Link Face
  // layout; the jaw moves with the actor's own voice.
  for (int a = 0; a < 2; ++a) {
    const std::string actor = a == 0 ? "A" : "B";
    const StreamRecord* face = Find(m, actor + "/face");
    ASSERT_NE(face, nullptr);
    EXPECT_EQ(face->count, 150 * color_ratio);
    const std::string csv = ReadFileToString(done->path + "/export/" + actor + "_face.csv").value();
    EXPECT_EQ(csv.rfind("Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,", 0), 0u);
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 151);
    EXPECT_NE(csv.find("\n" + label + ".000,61,"), std::string::npos);
    double jaw_speaking = 0, jaw_silent = 0;
    int n_speaking = 0, n_silent = 0;
    size_t pos = csv.find('\n') + 1;
    for (int64_t k = 0; k < 150; ++k) {
      const size_t end = csv.find('\n', pos);
      std::vector<std::string> cells = absl::StrSplit(csv.substr(pos, end - pos), ',');
      pos = end + 1;
      ASSERT_EQ(cells.size(), 63u);
      const double jaw = std::stod(cells[2 + ArkitIndex("JawOpen")]);
      const bool speaking = world_->SpeakerAt(world_->TrueTimeOfHouseFrame(static_cast<double>(start + k))) == a;
      (speaking ? jaw_speaking : jaw_silent) += jaw;
      ++(speaking ? n_speaking : n_silent);
    }
    ASSERT_GT(n_speaking, 0);
    ASSERT_GT(n_silent, 0);
    EXPECT_GT(jaw_speaking / n_speaking, 3 * jaw_silent / n_silent) << actor;
  }

  auto actions = ReadFileToString(done->path + "/export/actions.csv").value();
  EXPECT_EQ(std::count(actions.begin(), actions.end(), '\n'), 151);
  EXPECT_NE(actions.find("0," + label + ",STAND,STAND"), std::string::npos) << actions.substr(0, 80);

  auto report = VerifyBundle(done->path).value();
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
}

INSTANTIATE_TEST_SUITE_P(
    HouseClocks, SimTakeTest,
    ::testing::Values(HouseCase{"30", 35, {60, 1}, {30, 1}, {120, 1}},
                      // Drop-frame labels end to end, and a house generator that drifts too.
                      HouseCase{"29.97df", 20, {60000, 1001}, {30000, 1001}, {120000, 1001}}),
    [](const ::testing::TestParamInfo<HouseCase>& i) {
      return i.index == 0 ? std::string("House30") : std::string("House2997DfDrifting");
    });

}  // namespace
}  // namespace duet

namespace duet {
namespace {

// A head rig that drops out for a second mid-take: the take goes on, the gap is recorded with
// its cause, the stream re-attaches, and the console hears about it.
TEST(SimDropoutTest, UnpluggedRigLeavesGapsNotAShorterTake) {
  testing::TempDir dir;
  StudioConfig config = TestConfig(dir.path(), HouseCase{"30", 0, {60, 1}, {30, 1}, {120, 1}});
  config.options.device_timeout_s = 0.5;
  std::shared_ptr<sim::SimWorld> world;
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 3.0, &world);
  ASSERT_NE(studio, nullptr);
  auto events = studio->events().Subscribe(1024);
  ASSERT_TRUE(studio->Arm({.slate = "dropout"}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  const int64_t s = *take->start_frame;
  // B's rig is gone for house frames [s + 30, s + 60): one second, 60 color frames.
  world->ScheduleDropout(1, world->TrueTimeOfHouseFrame(static_cast<double>(s + 30)),
                         world->TrueTimeOfHouseFrame(static_cast<double>(s + 60)));
  ASSERT_TRUE(studio->StopTake({.after_seconds = 3.0}).ok());
  auto done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  auto m = ReadManifest(done.path).value();

  auto gap_total = [](const StreamRecord& r) {
    int64_t g = 0;
    for (const GapRecord& gr : r.gaps) g += gr.count;
    return g;
  };
  const StreamRecord* b_color = Find(m, "B/color");
  ASSERT_NE(b_color, nullptr);
  EXPECT_EQ(b_color->count + gap_total(*b_color), 180);
  // The frames lost on the bus, and those until the V4L2 rig's watchdog has re-opened the node
  // (no frame for 10 periods, then at most one 100 ms backoff: 6 frames at 60 fps).
  EXPECT_GE(gap_total(*b_color), 59);
  EXPECT_LE(gap_total(*b_color), 60 + 7);
  ASSERT_FALSE(b_color->gaps.empty());
  EXPECT_EQ(b_color->gaps[0].cause, "missing");
  EXPECT_NEAR(b_color->gaps[0].at, (s + 30) * 2, 1);
  const StreamRecord* b_main = Find(m, "B/mic/main");
  ASSERT_NE(b_main, nullptr);
  // Audio keeps its timeline: the lost second is silence in the file, listed as a gap. The ALSA
  // capture measures the overrun on the nominal rate over about two seconds of timestamps, so
  // B's -70 ppm makes it a few samples short or long (PcmCapture::Read).
  // (The exactness of the cut itself is FiveSecondTakeIsFrameExactOnEveryStream's business.)
  EXPECT_NEAR(static_cast<double>(b_main->count), 144000 * (1 + sim::SettingsIn(config.families).actors[1].audio_drift_ppm * 1e-6), 12.0);
  EXPECT_NEAR(gap_total(*b_main), 48000, 480);
  for (const char* name : {"A/color", "A/depth", "A/mic/main", "mocap"}) {
    EXPECT_TRUE(Find(m, name)->gaps.empty()) << name;
  }
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);

  bool lost = false, resumed = false;
  while (auto e = events->Next(0, nullptr)) {
    if (e->type != StudioEvent::Type::kDeviceFault || e->device_id != "B/rig") continue;
    if (e->lost) lost = true;
    if (lost && !e->lost) resumed = true;
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(resumed);
  studio->Shutdown();
}

// A stop whose frame has already passed would cut what was recorded: refused with the earliest
// stop still possible, and the take goes on to a stop that is still ahead.
TEST(SimStopTest, AStopInThePastIsRefusedWithTheEarliestPossible) {
  testing::TempDir dir;
  StudioConfig config = TestConfig(dir.path(), HouseCase{"30", 0, {60, 1}, {30, 1}, {120, 1}});
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 3.0, nullptr);
  ASSERT_NE(studio, nullptr);
  ASSERT_TRUE(studio->Arm({.slate = "late"}).ok());
  auto take = studio->StartTake(std::nullopt, 200);
  ASSERT_TRUE(take.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const FrameRate rate = studio->house().rate();
  const std::string past = Timecode::OfFrameCount(*take->start_frame + 5, rate).ToString();
  auto by_label = studio->StopTake({.at_label = past});
  ASSERT_EQ(by_label.status().code(), absl::StatusCode::kOutOfRange) << by_label.status();
  EXPECT_NE(by_label.status().message().find("earliest stop still possible is"), std::string::npos) << by_label.status();
  EXPECT_EQ(studio->StopTake({.after_seconds = 0.5}).status().code(), absl::StatusCode::kOutOfRange);
  ASSERT_TRUE(studio->StopTake({.after_seconds = 2.5}).ok());
  auto done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  EXPECT_EQ(*done.stop_frame - *done.start_frame, 75);
  auto report = VerifyBundle(done.path).value();
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
}

// A take across midnight: the house frame count runs on past 23:59:59:29, labels wrap, and the
// take is as exact as any other.
TEST(SimMidnightTest, ATakeAcrossMidnightIsExact) {
  testing::TempDir dir;
  StudioConfig config = TestConfig(dir.path(), HouseCase{"30", 35, {60, 1}, {30, 1}, {120, 1}});
  sim::SettingsIn(config.families).world.start_timecode = "23:59:54:00";
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 3.0);
  ASSERT_NE(studio, nullptr);
  const FrameRate house = config.house_rate;
  const int64_t day = house.frames_per_day();
  ASSERT_TRUE(studio->Arm({.slate = "midnight"}).ok());
  auto take = studio->StartTake("23:59:59:00", 0);
  ASSERT_TRUE(take.ok()) << take.status();
  EXPECT_EQ(*take->start_frame, day - 30);
  // A stop label after midnight is the next day's frame.
  ASSERT_TRUE(studio->StopTake({.at_label = "00:00:02:00"}).ok());
  auto done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  auto m = ReadManifest(done.path).value();
  EXPECT_EQ(m.start_frame, day - 30);
  EXPECT_EQ(m.stop_frame, day + 60);
  EXPECT_EQ(m.start_timecode, "23:59:59:00");
  EXPECT_EQ(m.stop_timecode, "00:00:02:00");
  for (const StreamRecord& s : m.streams) {
    // Audio holds the device's own samples (its drift against the house clock); frames are exact.
    if (s.kind != "audio") EXPECT_EQ(s.count, s.expected_count) << s.name;
    EXPECT_TRUE(s.gaps.empty()) << s.name;
    EXPECT_EQ(s.first_frame_timecode, "23:59:59:00") << s.name;
    if (s.kind == "audio") EXPECT_EQ(s.time_reference, (day - 30) * 1600) << s.name;
  }
  const StreamRecord* color = Find(m, "A/color");
  ASSERT_NE(color, nullptr);
  EXPECT_EQ(color->count, 180);
  for (const ExportRecord& e : m.exports) {
    if (e.kind == "audio") EXPECT_EQ(e.count, 90 * 1600) << e.file;
    if (e.kind == "bvh") EXPECT_EQ(e.count, 90) << e.file;
  }
  const auto verified = VerifyBundle(done.path).value();
  EXPECT_TRUE(verified.ok) << (verified.problems.empty() ? "" : verified.problems[0]);
  studio->Shutdown();
}

// Scripted sitting and walking show up in the exported action labels and skeletons; actor A's
// export is written on a configured skeleton (the studio's with longer bones).
TEST(SimActionTest, ScriptedSitAndWalkAreLabelled) {
  testing::TempDir dir;
  StudioConfig config = TestConfig(dir.path(), HouseCase{"30", 0, {60, 1}, {30, 1}, {120, 1}});
  motion::Skeleton tall = motion::StudioSkeleton();
  for (motion::Joint& j : tall.joints) j.offset = {j.offset[0] * 1.2, j.offset[1] * 1.2, j.offset[2] * 1.2};
  config.options.skeletons["A"] = tall;
  std::shared_ptr<sim::SimWorld> world;
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 2.0, &world);
  ASSERT_NE(studio, nullptr);
  ASSERT_TRUE(studio->Arm({.slate = "actions"}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  const int64_t s = *take->start_frame;
  auto at = [&](int64_t k) { return world->TrueTimeOfHouseFrame(static_cast<double>(s + k)); };
  world->ScheduleAction(0, sim::SimWorld::Action::kSit, at(20), at(70));
  world->ScheduleAction(1, sim::SimWorld::Action::kWalk, at(40), at(100));
  ASSERT_TRUE(studio->StopTake({.after_seconds = 4.0}).ok());
  auto done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const std::string csv = ReadFileToString(done.path + "/export/actions.csv").value();
  std::vector<std::string> lines = absl::StrSplit(csv, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 121u);
  for (int64_t k = 0; k < 120; ++k) {
    std::vector<std::string> cells = absl::StrSplit(lines[static_cast<size_t>(k + 1)], ',');
    ASSERT_EQ(cells.size(), 4u);
    if (k >= 21 && k < 69) EXPECT_EQ(cells[2], "SIT") << k;
    if (k < 18 || k >= 72) EXPECT_EQ(cells[2], "STAND") << k;
    if (k >= 48 && k < 92) EXPECT_EQ(cells[3], "WALK") << k;
    if (k < 32 || k >= 108) EXPECT_EQ(cells[3], "STAND") << k;
  }
  auto a_bvh = motion::ReadBvhFile(done.path + "/export/A.bvh").value();
  const int arm = a_bvh.skeleton.Find("LeftForeArm");
  ASSERT_GE(arm, 0);
  EXPECT_NEAR(a_bvh.skeleton.joints[static_cast<size_t>(arm)].offset[0],
              1.2 * motion::StudioSkeleton().joints[static_cast<size_t>(arm)].offset[0], 1e-6);
  // The walker's exported hips moved 0.8 m/s x 2 s = 160 cm along +Z.
  auto bvh = motion::ReadBvhFile(done.path + "/export/B.bvh").value();
  const double z0 = bvh.frames[30][2], z1 = bvh.frames[110][2];
  EXPECT_NEAR(z1 - z0, 160, 2);
  studio->Shutdown();
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

// The MCAP reference reader (@mcap/core, TypeScript) opens every stream's file, zstd and lz4
// chunks included, and reads the counts the manifest lists. Needs node and
// `npm ci --prefix tools/mcap-check` (./duet deps does it where npm's registry is reachable).
TEST(SimBundleTest, TheReferenceReaderOpensCompressedFiles) {
  const std::string tool = std::string(DUET_SOURCE_DIR) + "/tools/mcap-check";
  if (std::system("node --version > /dev/null 2>&1") != 0 || !std::filesystem::exists(tool + "/node_modules/@mcap/core")) {
    GTEST_SKIP() << "node or tools/mcap-check/node_modules missing (npm ci --prefix tools/mcap-check)";
  }
  testing::TempDir dir;
  StudioConfig c = testing::SmallStudioConfig(dir.path());
  c.options.compression.depth = mcap::Compression::kZstd;
  c.options.compression.face = mcap::Compression::kZstd;
  c.options.compression.mocap = mcap::Compression::kLz4;
  auto studio = testing::StartLockedStudio(c, 1.0);
  ASSERT_NE(studio, nullptr);
  ASSERT_TRUE(studio->Arm({.slate = "ref"}).ok());
  auto started = studio->StartTake(std::nullopt, 200);
  ASSERT_TRUE(started.ok());
  ASSERT_TRUE(studio->StopTake({.after_seconds = 2.0}).ok());
  auto done = studio->WaitForTake(started->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;
  const TakeManifest m = ReadManifest(done->path).value();
  std::string files;
  std::map<std::string, int64_t> counts;
  for (const StreamRecord& s : m.streams) {
    if (s.kind == "audio") continue;
    files += " '" + done->path + "/" + s.file + "'";
    counts["/" + s.name] = s.count;
  }
  const std::string out = dir.File("reader.txt");
  const int rc = std::system(("node '" + tool + "/check.js'" + files + " > '" + out + "' 2>&1").c_str());
  const std::string text = ReadFileToString(out).value_or("");
  ASSERT_EQ(rc, 0) << text;
  for (const auto& [topic, n] : counts) {
    EXPECT_NE(text.find(topic + " " + std::to_string(n) + " messages"), std::string::npos) << topic << "\n" << text;
  }
  EXPECT_NE(text.find("chunks zstd"), std::string::npos) << text;
  EXPECT_NE(text.find("chunks lz4"), std::string::npos) << text;
  EXPECT_NE(text.find("chunks none"), std::string::npos) << text;  // color
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
