// A take whose head rig A is a V4L2 camera (the fake UVC device behind the syscall seam) in the
// simulated studio: the files are checked against the camera's truth, with an unplug mid-take.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/v4l2.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/RawImage.pb.h"
#include "sim/sim.h"
#include "sim/sim_backends.h"
#include "tests/support/fake_usb.h"
#include "tests/support/fake_v4l2.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using testing::FakeV4l2;
using v4l2::FourCc;

const StreamRecord* Find(const TakeManifest& m, const std::string& name) {
  for (const StreamRecord& s : m.streams) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

int64_t GapTotal(const StreamRecord& r) {
  int64_t g = 0;
  for (const GapRecord& gr : r.gaps) g += gr.count;
  return g;
}

TEST(V4l2TakeTest, AnUnpluggedCameraLeavesAGapOfItsAbsenceAndTheFramesMatchTheTruth) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path() + "/fake");
  const Rational k30{30, 1};
  cam.AddUsbDevice("1-2", "8086", "0b07", "RS-A",
                   {{"video0", "1-2:1.0", false, {{FourCc("Z16 "), 320, 240, k30}}},
                    {"video1", "1-2:1.0", true, {}},
                    {"video2", "1-2:1.3", false, {{FourCc("MJPG"), 320, 240, k30}}}});
  cam.set_drift_ppm(40);
  BackendRegistry registry;
  sim::RegisterSimBackends(&registry);
  RegisterV4l2Backend(&registry, &cam, cam.sysfs_root(), cam.dev_root());
  auto config = ParseStudioConfig(R"({"actors": [
      {"name": "A", "color_width": 320, "color_height": 240, "color_rate": 30,
       "depth_width": 320, "depth_height": 240, "depth_rate": 30,
       "video": {"backend": "v4l2", "device": "RS-A", "watchdog_periods": 6}},
      {"name": "B", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48}]})", registry);
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = dir.path() + "/takes";
  FamilyStates families;
  auto built = BuildStudio(*config, SystemClock::Get(), registry, &families);
  const std::shared_ptr<sim::SimWorld> world = sim::WorldIn(families);
  ASSERT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  ASSERT_TRUE(studio->Start().ok());
  ASSERT_TRUE(studio->WaitForLock(5000).ok());
  std::this_thread::sleep_for(std::chrono::seconds(2));

  ASSERT_TRUE(studio->Arm({.slate = "v4l2"}).ok());
  auto take = studio->StartTake(std::nullopt, 0);
  ASSERT_TRUE(take.ok()) << take.status();
  const int64_t start = *take->start_frame;
  // Wait for the start frame, then pull the rig's USB cable for a second.
  while (*studio->house().FrameAt(SystemClock::Get()->Now()) < static_cast<double>(start) + 45) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  cam.Unplug("1-2");
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  cam.Replug("1-2");
  ASSERT_TRUE(studio->StopTake({.after_seconds = 5.0}).ok());  // 5 s after the start
  auto done = studio->WaitForTake(take->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;
  // The house clock's view of time is the timecode readings' (their latency included), which
  // is what every stream is placed by: the truth is compared through the same offset.
  const MonoNs probe = SystemClock::Get()->Now();
  const double house_offset = *studio->house().FrameAt(probe) - world->HouseFrameAtTrueTime(static_cast<double>(probe));
  studio->Shutdown();
  auto m = ReadManifest(done->path).value();
  const int64_t frames = m.stop_frame - start;
  ASSERT_EQ(frames, 150);

  // The house position of a true time, from the simulated generator's truth.
  auto position = [&](MonoNs t) { return world->HouseFrameAtTrueTime(static_cast<double>(t)) + house_offset; };
  EXPECT_LT(std::abs(house_offset), 0.5);
  const auto truth = cam.delivered();
  for (const char* name : {"A/color", "A/depth"}) {
    SCOPED_TRACE(name);
    const StreamRecord* r = Find(m, name);
    ASSERT_NE(r, nullptr);
    EXPECT_EQ(r->first_frame, start);
    EXPECT_EQ(r->count + GapTotal(*r), frames);
    // The camera was away for at least a second: at least 30 frames are a gap, and the gap is
    // no longer than the unplug plus the re-open (its backoff and a frame or two).
    EXPECT_GE(GapTotal(*r), 30);
    EXPECT_LE(GapTotal(*r), 30 + 30);
    const std::string node = cam.dev_root() + (std::string(name) == "A/color" ? "/video2" : "/video0");
    // What the camera delivered inside the take (slots [start, stop): house positions from
    // start - 0.5 to stop - 0.5) is in the file; a frame within 0.1 of a slot edge may fall
    // either side.
    int64_t surely = 0, maybe = 0;
    for (const auto& t : truth) {
      if (t.node != node || t.error) continue;
      const double p = position(t.exposure_ns);
      const double lo = static_cast<double>(start) - 0.5, hi = static_cast<double>(m.stop_frame) - 0.5;
      if (p > lo + 0.1 && p < hi - 0.1) ++surely;
      if (p > lo - 0.1 && p < hi + 0.1) ++maybe;
    }
    // A free-running camera whose phase sits near a slot edge may slip one frame (a duplicate
    // dropped, a one-frame gap) while its line is learnt again after the re-open.
    const int64_t slips = r->drops.count("duplicate") ? r->drops.at("duplicate") : 0;
    EXPECT_LE(slips, 1);
    EXPECT_GE(r->count + slips, surely);
    EXPECT_LE(r->count, maybe);
    auto map = MappedFile::Open(done->path + "/" + r->file).value();
    auto scan = mcap::Scan(map.view()).value();
    ASSERT_EQ(scan.messages.size(), static_cast<size_t>(r->count));
    int64_t checked = 0, with_clock = 0;
    for (const mcap::Message& msg : scan.messages) {
      int64_t house_frame = 0, stamp = 0;
      bool has_clock = false;
      std::string data;
      if (std::string(name) == "A/color") {
        foxglove::CompressedImage img;
        ASSERT_TRUE(img.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
        house_frame = img.house_frame();
        stamp = img.device_timestamp_ns();
        has_clock = img.has_hardware_clock();
        data = img.data();
      } else {
        foxglove::RawImage img;
        ASSERT_TRUE(img.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
        house_frame = img.house_frame();
        stamp = img.device_timestamp_ns();
        has_clock = img.has_hardware_clock() && img.hardware_clock().has_pts();
        data = img.data();
        EXPECT_EQ(data.size(), 320u * 240 * 2);
      }
      if (has_clock) ++with_clock;
      // The frame in slot h was exposed within half a frame of house frame h (plus the fit's
      // error): the camera's truth, found by the stamp it gave.
      for (const auto& t : truth) {
        if (t.node != node || t.stamp_ns != stamp) continue;
        EXPECT_NEAR(position(t.exposure_ns), static_cast<double>(house_frame), 0.6) << "sequence " << t.sequence;
        EXPECT_EQ(FakeV4l2::MarkerOf(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(data.data()), data.size())),
                  t.sequence);
        ++checked;
        break;
      }
    }
    EXPECT_EQ(checked, r->count);
    // The depth node has a UVC metadata node beside it; the color node has none.
    if (std::string(name) == "A/depth") {
      EXPECT_GE(with_clock, r->count - 2);
    } else {
      EXPECT_EQ(with_clock, 0);
    }
  }
  // B's simulated rig and every microphone went on untouched.
  for (const char* name : {"B/color", "B/depth", "A/mic/main", "mocap"}) {
    ASSERT_NE(Find(m, name), nullptr) << name;
    EXPECT_TRUE(Find(m, name)->gaps.empty()) << name;
  }
  EXPECT_EQ(Find(m, "A/face"), nullptr);  // no phone configured, and a V4L2 rig has no face
  auto verified = VerifyBundle(done->path);
  ASSERT_TRUE(verified.ok());
  EXPECT_TRUE(verified->ok);
}

// With the rig's USB identity configured, hotplug re-opens the camera the moment it is back: a
// rig unplugged for 2 s leaves a gap of 2 s on each of its streams, give or take the frame the
// driver needs to start streaming.
TEST(UsbHotplugTakeTest, ARigUnpluggedForTwoSecondsLeavesATwoSecondGapOnEveryStream) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path() + "/fake");
  const Rational k30{30, 1};
  cam.AddUsbDevice("1-2", "8086", "0b07", "RS-A",
                   {{"video0", "1-2:1.0", false, {{FourCc("Z16 "), 320, 240, k30}}},
                    {"video2", "1-2:1.3", false, {{FourCc("MJPG"), 320, 240, k30}}}});
  testing::FakeUsbBus bus;
  const UsbDeviceId rig{0x8086, 0x0b07, "RS-A", "1-2"};
  bus.Plug(rig);
  BackendRegistry registry;
  sim::RegisterSimBackends(&registry);
  RegisterV4l2Backend(&registry, &cam, cam.sysfs_root(), cam.dev_root(), [&bus] { return bus.NewContext(); });
  auto config = ParseStudioConfig(R"({"actors": [
      {"name": "A", "rig_usb": "8086:0b07:RS-A", "color_width": 320, "color_height": 240, "color_rate": 30,
       "depth_width": 320, "depth_height": 240, "depth_rate": 30, "video": {"backend": "v4l2", "watchdog_periods": 6}},
      {"name": "B", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48}]})", registry);
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = dir.path() + "/takes";
  auto built = BuildStudio(*config, SystemClock::Get(), registry, nullptr);
  ASSERT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  ASSERT_TRUE(studio->Start().ok());
  ASSERT_TRUE(studio->WaitForLock(5000).ok());
  auto events = studio->events().Subscribe(1024);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ASSERT_TRUE(studio->Arm({.slate = "usb", .take_number = 0, .overwrite = false, .scenario = {}, .notes = ""}).ok());
  auto take = studio->StartTake(std::nullopt, 0);
  ASSERT_TRUE(take.ok());
  const int64_t start = *take->start_frame;
  while (*studio->house().FrameAt(SystemClock::Get()->Now()) < static_cast<double>(start) + 30) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  cam.Unplug("1-2");
  bus.Unplug("1-2");
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  cam.Replug("1-2");
  bus.Plug(rig);
  ASSERT_TRUE(studio->StopTake({.at_label = std::nullopt, .after_seconds = 5.0}).ok());
  auto done = studio->WaitForTake(take->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;
  studio->Shutdown();
  auto m = ReadManifest(done->path).value();
  for (const char* name : {"A/color", "A/depth"}) {
    const StreamRecord* r = Find(m, name);
    ASSERT_NE(r, nullptr) << name;
    EXPECT_EQ(r->count + GapTotal(*r), 150) << name;
    // 2 s is 60 frames; the re-open follows the arrival at once (no backoff), plus a frame for
    // the first buffer and one for the slot edges.
    EXPECT_GE(GapTotal(*r), 59) << name;
    EXPECT_LE(GapTotal(*r), 64) << name;
    std::string gaps;
    for (const GapRecord& g : r->gaps) gaps += absl::StrCat(" ", g.at - start, "+", g.count, " ", g.cause);
    ASSERT_FALSE(r->gaps.empty()) << name;
    // Besides the unplug's gap, at most a one-frame slip (with its duplicate) while the re-opened
    // camera's line is learnt again.
    const int64_t slips = r->drops.count("duplicate") ? r->drops.at("duplicate") : 0;
    EXPECT_LE(r->gaps.size(), 1u + static_cast<size_t>(slips)) << name << gaps;
    EXPECT_LE(slips, 1) << name;
    EXPECT_LE(r->gaps[0].count, 63) << name << gaps;
    EXPECT_GE(r->gaps[0].count, 59) << name << gaps;
    EXPECT_NEAR(static_cast<double>(r->gaps[0].at), static_cast<double>(start + 30), 2.0) << name;
  }
  bool left = false, back = false;
  while (auto e = events->Next(0, nullptr)) {
    if (e->type != StudioEvent::Type::kDeviceFault || e->device_id != "A/rig") continue;
    if (e->lost && e->detail.find("USB rig 8086:0b07:RS-A left 1-2") != std::string::npos) left = true;
    if (left && !e->lost) back = true;
  }
  EXPECT_TRUE(left);
  EXPECT_TRUE(back);
  EXPECT_TRUE(VerifyBundle(done->path)->ok);
}

}  // namespace
}  // namespace duet
