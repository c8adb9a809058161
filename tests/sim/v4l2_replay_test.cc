// Replay of a V4L2 rig: a take whose head rig A is the fake UVC camera behind the syscall seam
// (MJPEG color, Z16 depth with a UVC metadata node beside it), recorded with every seam logged,
// replays from its log through the same buffer path (sequence and size checks, metadata
// pairing, the counter, the clock fit) to the same files, without opening a node.

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "daemon/replay/replay.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/v4l2.h"
#include "sim/sim_backends.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/fake_v4l2.h"
#include "tests/support/service_take.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using testing::FakeV4l2;
using v4l2::FourCc;

// Records a 2 s take (the camera pulled for 0.6 s in it when `unplug`), replays it and compares.
void RecordAndReplay(bool unplug) {
  testing::TempDir dir, replayed;
  FakeV4l2 cam(dir.path() + "/fake");
  const Rational k30{30, 1};
  cam.AddUsbDevice("1-2", "8086", "0b07", "RS-A",
                   {{"video0", "1-2:1.0", false, {{FourCc("Z16 "), 160, 120, k30}}},
                    {"video1", "1-2:1.0", true, {}},
                    {"video2", "1-2:1.3", false, {{FourCc("MJPG"), 160, 120, k30}}}});
  cam.set_drift_ppm(40);
  BackendRegistry registry;
  sim::RegisterSimBackends(&registry);
  RegisterV4l2Backend(&registry, &cam, cam.sysfs_root(), cam.dev_root());
  auto config = ParseStudioConfig(R"({"device_log": {"enabled": true, "preroll_s": 60}, "actors": [
      {"name": "A", "color_width": 160, "color_height": 120, "color_rate": 30,
       "depth_width": 160, "depth_height": 120, "depth_rate": 30,
       "video": {"backend": "v4l2", "device": "RS-A"}},
      {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}]})", registry);
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = dir.path() + "/takes";
  auto built = BuildStudio(*config, SystemClock::Get(), registry, nullptr);
  ASSERT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  ASSERT_TRUE(studio->Start().ok());
  ASSERT_TRUE(studio->WaitForLock(5000).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  auto take = testing::RecordServiceTake(studio.get(), 2.0, "v4l2", [&](const v1::Take&) {
    if (!unplug) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(900));
    cam.Unplug("1-2");
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
    cam.Replug("1-2");
  });
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_EQ(take->state, TakeState::kComplete) << take->failure;
  studio->Shutdown();
  const TakeManifest original = ReadManifest(take->path).value();
  for (const StreamRecord& s : original.streams) {
    if (s.name != "A/color" && s.name != "A/depth") continue;
    if (unplug) {
      EXPECT_FALSE(s.gaps.empty()) << s.name;  // the camera's absence is in the take
    } else {
      EXPECT_EQ(s.count, s.expected_count) << s.name;
    }
  }
  ASSERT_TRUE(std::filesystem::exists(take->path + "/devicelog/A/rig.mcap"));

  ReplayOptions o;
  o.log_dir = take->path;
  o.root = replayed.path();
  auto r = RunReplay(o);  // the studio's own backends: no fake camera, no node opened
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->takes.size(), 1u);
  EXPECT_EQ(r->takes[0].state, "complete");
  EXPECT_EQ(testing::ReplayDigest(r->takes[0].path).value(), testing::ReplayDigest(take->path).value())
      << testing::ManifestDiff(take->path, r->takes[0].path);
  auto report = VerifyBundle(r->takes[0].path);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->ok) << (report->problems.empty() ? "" : report->problems[0]);
}

TEST(ReplayTest, AV4l2TakeReplaysToTheSameFiles) { RecordAndReplay(false); }

// The node's loss and re-open are on the rig's "events" seam: the replay loses and regains the
// stream where the original did, and re-anchors the restarted counter the same way.
TEST(ReplayTest, AV4l2TakeWithTheCameraPulledReplaysToTheSameFiles) { RecordAndReplay(true); }

}  // namespace
}  // namespace duet
