// Ready to roll on the simulated studio: readiness in the arm reply, a start that waits for its
// devices, each device's actual first frame in the start reply and take.json (checked against the
// simulation's truth), and arm/start/stop made idempotent by request ids.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <future>
#include <thread>

#include "daemon/config.h"
#include "daemon/core/verify.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using std::chrono::milliseconds;

const DeviceReadiness* FindReadiness(const std::vector<DeviceReadiness>& all, const std::string& id) {
  for (const DeviceReadiness& r : all) {
    if (r.device_id == id) return &r;
  }
  return nullptr;
}

const DeviceStartRecord* FindStart(const std::vector<DeviceStartRecord>& all, const std::string& id) {
  for (const DeviceStartRecord& d : all) {
    if (d.device_id == id) return &d;
  }
  return nullptr;
}

StudioConfig Config(const std::string& root) {
  StudioConfig c = testing::SmallStudioConfig(root);
  c.options.device_timeout_s = 0.5;
  return c;
}

double Now() { return static_cast<double>(SystemClock::Get()->Now()); }

TEST(ReadyToRollTest, AStartWhenReadyWaitsForAnUnpluggedRigAndEveryDeviceBeginsOnTheStartFrame) {
  testing::TempDir dir;
  std::shared_ptr<sim::SimWorld> world;
  auto studio = testing::StartLockedStudio(Config(dir.path()), 1.0, &world);
  ASSERT_NE(studio, nullptr);
  const double back = Now() + 2.5e9;
  world->ScheduleDropout(1, Now(), back);
  std::this_thread::sleep_for(milliseconds(1000));  // past the device timeout: B's rig is lost

  auto armed = studio->Arm({.slate = "ready"});
  ASSERT_TRUE(armed.ok()) << armed.status();
  const DeviceReadiness* b = FindReadiness(armed->not_ready, "B/rig");
  ASSERT_NE(b, nullptr) << NotReadySummary(armed->not_ready);
  EXPECT_NE(b->reason.find("no data"), std::string::npos) << b->reason;
  EXPECT_EQ(FindReadiness(armed->not_ready, "A/rig"), nullptr) << NotReadySummary(armed->not_ready);
  EXPECT_EQ(FindReadiness(armed->not_ready, "mocap"), nullptr);

  auto take = studio->StartTake(
      StartRequest{.lead_ms = 300, .when_ready = true, .ready_timeout_ms = 10000, .wait_first_frames = true});
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_TRUE(take->start_frame.has_value());
  // It started only once B's rig was back (and then after the lead).
  EXPECT_GT(world->TrueTimeOfHouseFrame(static_cast<double>(*take->start_frame)), back + 250e6);
  ASSERT_EQ(take->device_starts.size(), 7u);
  for (const DeviceStartRecord& d : take->device_starts) {
    EXPECT_EQ(d.first_frame, *take->start_frame) << d.device_id;
    EXPECT_EQ(d.late_frames, 0) << d.device_id;
    for (const StreamStartRecord& s : d.streams) EXPECT_EQ(s.late_frames, 0) << s.stream;
  }
  ASSERT_TRUE(studio->StopTake({.after_seconds = 3.0}).ok());
  const TakeInfo done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = ReadManifest(done.path).value();
  ASSERT_EQ(m.device_starts.size(), 7u);
  for (const DeviceStartRecord& d : m.device_starts) {
    EXPECT_EQ(d.first_timecode, m.start_timecode) << d.device_id;
  }
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);
  studio->Shutdown();
}

TEST(ReadyToRollTest, ARigThatComesInLateIsNamedWithItsActualFirstFrame) {
  testing::TempDir dir;
  std::shared_ptr<sim::SimWorld> world;
  auto studio = testing::StartLockedStudio(Config(dir.path()), 1.0, &world);
  ASSERT_NE(studio, nullptr);
  ASSERT_TRUE(studio->Arm({.slate = "late"}).ok());
  const FrameRate rate = studio->house().rate();
  const int64_t start = static_cast<int64_t>(std::ceil(*studio->house().FrameAt(SystemClock::Get()->Now()))) + 15;
  // B's rig delivers nothing from now until ten frames into the take (true time).
  constexpr int64_t kLate = 10;
  world->ScheduleDropout(1, Now(), world->TrueTimeOfHouseFrame(static_cast<double>(start + kLate)));
  auto take = studio->StartTake(StartRequest{.at_label = Timecode::OfFrameCount(start, rate).ToString(),
                                             .wait_first_frames = true});
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_EQ(*take->start_frame, start);
  const DeviceStartRecord* a = FindStart(take->device_starts, "A/rig");
  const DeviceStartRecord* b = FindStart(take->device_starts, "B/rig");
  const DeviceStartRecord* mocap = FindStart(take->device_starts, "mocap");
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  ASSERT_NE(mocap, nullptr);
  EXPECT_EQ(a->late_frames, 0);
  EXPECT_EQ(mocap->late_frames, 0);
  // The first frame after the outage: within a frame of the truth (a frame straddling its end
  // may fall either side), or as much later as the V4L2 rig takes to re-open the node its
  // watchdog gave up on (at most one 100 ms backoff: 3 house frames at 30).
  EXPECT_GE(static_cast<double>(b->late_frames), kLate - 1.0) << b->first_timecode;
  EXPECT_LE(static_cast<double>(b->late_frames), kLate + 4.0) << b->first_timecode;
  EXPECT_EQ(b->first_frame, start + b->late_frames);
  for (const StreamStartRecord& s : b->streams) {
    EXPECT_GE(static_cast<double>(s.late_frames), kLate - 1.0) << s.stream;
    EXPECT_LE(static_cast<double>(s.late_frames), kLate + 4.0) << s.stream;
  }
  // B's microphones lost the same stretch (an overrun on the bus) and came back on their own.
  const DeviceStartRecord* b_mics = FindStart(take->device_starts, "B/mics");
  ASSERT_NE(b_mics, nullptr);
  EXPECT_NEAR(static_cast<double>(b_mics->late_frames), kLate, 1.0) << b_mics->first_timecode;

  ASSERT_TRUE(studio->StopTake({.after_seconds = 3.0}).ok());
  const TakeInfo done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = ReadManifest(done.path).value();
  const DeviceStartRecord* mb = FindStart(m.device_starts, "B/rig");
  ASSERT_NE(mb, nullptr);
  EXPECT_EQ(mb->first_frame, b->first_frame);
  EXPECT_EQ(mb->first_timecode, Timecode::OfFrameCount(b->first_frame, rate).ToString());
  // GetTake reads it back.
  auto got = studio->GetTake(done.id);
  ASSERT_TRUE(got.ok());
  const DeviceStartRecord* gb = FindStart(got->first.device_starts, "B/rig");
  ASSERT_NE(gb, nullptr);
  EXPECT_EQ(gb->late_frames, b->late_frames);
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);
  studio->Shutdown();
}

TEST(ReadyToRollTest, RequestIdsMakeArmStartAndStopIdempotent) {
  testing::TempDir dir;
  auto studio = testing::StartLockedStudio(Config(dir.path()), 1.0);
  ASSERT_NE(studio, nullptr);
  auto arm1 = studio->Arm({.slate = "idem", .request_id = "arm-1"});
  ASSERT_TRUE(arm1.ok()) << arm1.status();
  auto arm2 = studio->Arm({.slate = "idem", .request_id = "arm-1"});
  ASSERT_TRUE(arm2.ok()) << arm2.status();
  EXPECT_EQ(arm2->id, arm1->id);
  // Without the id, arming again is refused: the take is armed.
  EXPECT_EQ(studio->Arm({.slate = "idem"}).status().code(), absl::StatusCode::kFailedPrecondition);

  auto start1 = studio->StartTake(StartRequest{.lead_ms = 300, .request_id = "start-1"});
  ASSERT_TRUE(start1.ok()) << start1.status();
  auto start2 = studio->StartTake(StartRequest{.lead_ms = 300, .request_id = "start-1"});
  ASSERT_TRUE(start2.ok()) << start2.status();
  EXPECT_EQ(start2->start_frame, start1->start_frame);
  EXPECT_EQ(studio->StartTake(StartRequest{.request_id = "arm-1"}).status().code(), absl::StatusCode::kInvalidArgument);

  auto stop1 = studio->StopTake({.after_seconds = 1.0, .request_id = "stop-1"});
  ASSERT_TRUE(stop1.ok()) << stop1.status();
  auto stop2 = studio->StopTake({.after_seconds = 1.0, .request_id = "stop-1"});
  ASSERT_TRUE(stop2.ok()) << stop2.status();
  EXPECT_EQ(stop2->stop_frame, stop1->stop_frame);
  EXPECT_EQ(studio->StopTake({.after_seconds = 1.0}).status().code(), absl::StatusCode::kFailedPrecondition);

  const TakeInfo done = studio->WaitForTake(arm1->id, 30000).value();
  EXPECT_EQ(done.state, TakeState::kComplete) << done.failure;
  // One take, once: a repeat after the take ended still answers what the stop did.
  EXPECT_EQ(studio->ListTakes().size(), 1u);
  auto stop3 = studio->StopTake({.request_id = "stop-1"});
  ASSERT_TRUE(stop3.ok());
  EXPECT_EQ(stop3->stop_frame, stop1->stop_frame);
  studio->Shutdown();
}

TEST(ReadyToRollTest, AWaitingStartGivesUpNamingWhatIsNotReadyAndEndsWhenTheTakeIsAborted) {
  testing::TempDir dir;
  std::shared_ptr<sim::SimWorld> world;
  auto studio = testing::StartLockedStudio(Config(dir.path()), 1.0, &world);
  ASSERT_NE(studio, nullptr);
  world->ScheduleDropout(1, Now(), Now() + 60e9);
  std::this_thread::sleep_for(milliseconds(1000));
  ASSERT_TRUE(studio->Arm({.slate = "never"}).ok());

  // Not ready in time: DEADLINE_EXCEEDED naming the rig. Not kept under its id: the retry waits again.
  for (int i = 0; i < 2; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = studio->StartTake(StartRequest{.when_ready = true, .ready_timeout_ms = 800, .request_id = "go"});
    EXPECT_EQ(r.status().code(), absl::StatusCode::kDeadlineExceeded) << r.status();
    EXPECT_NE(r.status().message().find("B/rig"), std::string::npos) << r.status();
    EXPECT_GE(std::chrono::steady_clock::now() - t0, milliseconds(750));
  }
  EXPECT_EQ(studio->Snapshot().current_take->state, TakeState::kArmed);

  auto waiting = std::async(std::launch::async, [&] {
    return studio->StartTake(StartRequest{.when_ready = true, .ready_timeout_ms = 30000});
  });
  std::this_thread::sleep_for(milliseconds(300));
  ASSERT_TRUE(studio->AbortTake().ok());
  ASSERT_EQ(waiting.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_EQ(waiting.get().status().code(), absl::StatusCode::kAborted);
  EXPECT_FALSE(studio->Snapshot().current_take.has_value());
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
