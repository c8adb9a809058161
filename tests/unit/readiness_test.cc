// Ready to roll: the readiness judgment, idempotent commands by request id, and where each
// device's data began in a take.

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "daemon/core/health.h"
#include "daemon/core/readiness.h"
#include "daemon/core/recorder.h"
#include "daemon/core/request_log.h"

namespace duet {
namespace {

StreamStatus Stream(const std::string& name, int64_t points) {
  StreamStatus s;
  s.descriptor.name = name;
  s.fit.points = points;
  return s;
}

DeviceStatus Device(const std::string& id, const std::string& kind, std::vector<StreamStatus> streams) {
  DeviceStatus d;
  d.info.id = id;
  d.info.kind = kind;
  d.streams = std::move(streams);
  return d;
}

const DeviceReadiness* Find(const std::vector<DeviceReadiness>& all, const std::string& id) {
  for (const DeviceReadiness& r : all) {
    if (r.device_id == id) return &r;
  }
  return nullptr;
}

TEST(ReadinessTest, EachDeviceIsJudgedOnItsLockDataFitAndHealth) {
  DeviceStatus lost = Device("B/rig", "head_rig", {Stream("B/color", 400)});
  lost.lost = true;
  lost.detail = "B/color: no data";
  DeviceStatus phone = Device("A/phone", "phone", {Stream("A/face", 400)});
  phone.degraded = true;
  phone.detail = "battery low (12 %)";
  const std::vector<DeviceStatus> devices = {
      Device("house-tc", "timecode", {}),
      Device("A/rig", "head_rig", {Stream("A/color", 400), Stream("A/mics", 300)}),
      lost,
      Device("mocap", "mocap", {Stream("mocap", kMinFitPoints - 1)}),
      phone,
  };
  const std::vector<ReadinessCheck> checks = {{"vicon-trigger", [] { return std::string("no peer"); }},
                                              {"other", [] { return std::string(); }}};

  const auto locked = JudgeReadiness(LockState::kLocked, devices, checks);
  ASSERT_EQ(locked.size(), devices.size() + checks.size());
  EXPECT_TRUE(Find(locked, "house-tc")->ready);
  EXPECT_TRUE(Find(locked, "A/rig")->ready);
  EXPECT_TRUE(Find(locked, "A/rig")->reason.empty());
  EXPECT_FALSE(Find(locked, "B/rig")->ready);
  EXPECT_EQ(Find(locked, "B/rig")->reason, "B/color: no data");
  EXPECT_FALSE(Find(locked, "mocap")->ready);
  EXPECT_EQ(Find(locked, "mocap")->reason, "mocap: clock fit settling (15 of 16 points)");
  EXPECT_FALSE(Find(locked, "A/phone")->ready);
  EXPECT_EQ(Find(locked, "A/phone")->reason, "battery low (12 %)");
  EXPECT_FALSE(Find(locked, "vicon-trigger")->ready);
  EXPECT_TRUE(Find(locked, "other")->ready);
  EXPECT_EQ(NotReadySummary(locked),
            "B/rig: B/color: no data; mocap: mocap: clock fit settling (15 of 16 points); A/phone: battery low (12 %); "
            "vicon-trigger: no peer");

  const auto free_running = JudgeReadiness(LockState::kFreeRunning, devices, {});
  EXPECT_FALSE(Find(free_running, "house-tc")->ready);
  EXPECT_EQ(Find(free_running, "house-tc")->reason, std::string("house timecode ") + LockStateName(LockState::kFreeRunning));
  EXPECT_TRUE(Find(free_running, "A/rig")->ready);
}

TEST(RequestLogTest, ARepeatAnswersTheFirstRunWithoutRunningAgain) {
  RequestLog log;
  int runs = 0;
  auto arm = [&]() -> absl::StatusOr<TakeInfo> {
    ++runs;
    TakeInfo t;
    t.id = "2026-12-16/scene_00" + std::to_string(runs);
    return t;
  };
  EXPECT_EQ(log.Run("r1", "arm", arm)->id, "2026-12-16/scene_001");
  EXPECT_EQ(log.Run("r1", "arm", arm)->id, "2026-12-16/scene_001");
  EXPECT_EQ(runs, 1);
  // No id: no memory.
  EXPECT_EQ(log.Run("", "arm", arm)->id, "2026-12-16/scene_002");
  EXPECT_EQ(log.Run("", "arm", arm)->id, "2026-12-16/scene_003");
  // A refusal is an answer too...
  auto refused = [&]() -> absl::StatusOr<TakeInfo> {
    ++runs;
    return absl::FailedPreconditionError("no take is armed");
  };
  EXPECT_EQ(log.Run("r2", "start", refused).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(log.Run("r2", "start", arm).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(runs, 4);
  // ...the same id for another command is a client's mistake...
  auto other = log.Run("r1", "stop", arm);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(other.status().message().find("was used for arm"), std::string::npos) << other.status();
  // ...and a bad id is refused before anything runs.
  EXPECT_EQ(log.Run("has space", "arm", arm).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(log.Run(std::string(129, 'x'), "arm", arm).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(runs, 4);
}

TEST(RequestLogTest, ATransientRefusalIsNotKeptSoARetryRunsAgain) {
  RequestLog log;
  int runs = 0;
  auto flaky = [&]() -> absl::StatusOr<TakeInfo> {
    if (++runs < 3) return runs == 1 ? absl::UnavailableError("no lock") : absl::DeadlineExceededError("not ready");
    TakeInfo t;
    t.id = "started";
    return t;
  };
  EXPECT_EQ(log.Run("s", "start", flaky).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(log.Run("s", "start", flaky).status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(log.Run("s", "start", flaky)->id, "started");
  EXPECT_EQ(log.Run("s", "start", flaky)->id, "started");
  EXPECT_EQ(runs, 3);
}

TEST(RequestLogTest, ARepeatWhileTheFirstRunsWaitsForItsAnswer) {
  RequestLog log;
  std::atomic<int> runs{0};
  std::atomic<bool> running{false};
  auto slow = [&]() -> absl::StatusOr<TakeInfo> {
    ++runs;
    running = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    TakeInfo t;
    t.id = "waited";
    return t;
  };
  absl::StatusOr<TakeInfo> first = absl::UnknownError("");
  std::thread t([&] { first = log.Run("w", "start", slow); });
  while (!running) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const auto second = log.Run("w", "start", slow);
  t.join();
  ASSERT_TRUE(first.ok());
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(second->id, "waited");
  EXPECT_EQ(runs, 1);
}

TEST(RequestLogTest, TheOldestIdsAreForgottenPastItsCapacity) {
  RequestLog log(2);
  int runs = 0;
  auto fn = [&]() -> absl::StatusOr<TakeInfo> {
    TakeInfo t;
    t.id = std::to_string(++runs);
    return t;
  };
  EXPECT_EQ(log.Run("a", "arm", fn)->id, "1");
  EXPECT_EQ(log.Run("b", "arm", fn)->id, "2");
  EXPECT_EQ(log.Run("c", "arm", fn)->id, "3");
  EXPECT_EQ(log.size(), 2u);
  EXPECT_EQ(log.Run("c", "arm", fn)->id, "3");
  EXPECT_EQ(log.Run("a", "arm", fn)->id, "4");  // forgotten: runs again
}

TEST(DeviceStartsTest, ADeviceBeginsWhenItsLastStreamDoes) {
  const FrameRate house = FrameRate::Parse("30").value();
  const int64_t start = 1'080'000;  // 10:00:00:00
  auto rec = [](const std::string& name, int64_t first) {
    StreamStartRecord r;
    r.stream = name;
    r.first_frame = first;
    return r;
  };
  const auto starts = GroupDeviceStarts(start, house,
                                        {{"A/rig", rec("A/color", start)},
                                         {"B/rig", rec("B/color", start + 12)},
                                         {"A/rig", rec("A/mics", start)},
                                         {"B/rig", rec("B/mics", start + 11)},
                                         {"mocap", rec("mocap", -1)}});
  ASSERT_EQ(starts.size(), 3u);
  EXPECT_EQ(starts[0].device_id, "A/rig");
  EXPECT_EQ(starts[0].first_frame, start);
  EXPECT_EQ(starts[0].late_frames, 0);
  EXPECT_EQ(starts[0].first_timecode, "10:00:00:00");
  ASSERT_EQ(starts[0].streams.size(), 2u);
  EXPECT_EQ(starts[1].device_id, "B/rig");
  EXPECT_EQ(starts[1].first_frame, start + 12);
  EXPECT_EQ(starts[1].late_frames, 12);
  EXPECT_EQ(starts[1].first_timecode, "10:00:00:12");
  EXPECT_EQ(starts[1].streams[1].stream, "B/mics");
  EXPECT_EQ(starts[1].streams[1].late_frames, 11);
  EXPECT_EQ(starts[1].streams[1].first_timecode, "10:00:00:11");
  EXPECT_EQ(starts[2].device_id, "mocap");
  EXPECT_EQ(starts[2].first_frame, -1);
  EXPECT_TRUE(starts[2].first_timecode.empty());
  EXPECT_TRUE(starts[2].streams[0].first_timecode.empty());
}

}  // namespace
}  // namespace duet
