// duet.v1.Monitor over an in-process channel on a simulated studio: meters at 20 a second per
// actor for every microphone, stamped with the timecode of their samples; the house timecode
// ten times a second; watchers that never slow capture.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <thread>

#include "daemon/service/monitor_service.h"
#include "daemon/service/studio_service.h"
#include "duet/v1/monitor.grpc.pb.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

class MonitorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    studio_ = testing::StartLockedStudio(testing::SmallStudioConfig(dir_.path()));
    ASSERT_NE(studio_, nullptr);
    monitor_ = std::make_unique<MonitorService>(studio_.get());
    grpc::ServerBuilder builder;
    builder.RegisterService(monitor_.get());
    server_ = builder.BuildAndStart();
    stub_ = v1::Monitor::NewStub(server_->InProcessChannel({}));
  }
  void TearDown() override {
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
    studio_->Shutdown();
  }

  testing::TempDir dir_;
  std::unique_ptr<Studio> studio_;
  std::unique_ptr<MonitorService> monitor_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::Monitor::Stub> stub_;
};

TEST_F(MonitorTest, MetersComeTwentyTimesASecondPerActorOnTheirSamplesTimecode) {
  grpc::ClientContext ctx;
  auto reader = stub_->WatchMeters(&ctx, {});
  std::map<std::string, int> per_actor;
  v1::Meters m;
  const auto t0 = std::chrono::steady_clock::now();
  int64_t worst_latency_ns = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(3) && reader->Read(&m)) {
    ++per_actor[m.actor()];
    ASSERT_EQ(m.mics_size(), 2);
    EXPECT_EQ(m.mics(0).mic(), "main");
    EXPECT_EQ(m.mics(1).mic(), "backup");
    EXPECT_EQ(m.window_samples(), 2400u);
    for (const v1::MicMeter& mic : m.mics()) {
      EXPECT_LE(mic.peak_dbfs(), 0.0);
      EXPECT_GE(mic.peak_dbfs(), mic.rms_dbfs());
    }
    EXPECT_TRUE(m.mics(0).live() != m.mics(1).live());
    ASSERT_TRUE(m.has_timecode());
    // The timecode is that of the window's first sample on the house line.
    const auto frame = studio_->house().FrameAt(m.capture_monotonic_ns());
    ASSERT_TRUE(frame.has_value());
    const int64_t day = studio_->house().rate().frames_per_day();
    EXPECT_EQ(m.timecode().frame(), static_cast<int64_t>(std::floor(*frame)) % day);
    worst_latency_ns = std::max(worst_latency_ns, SystemClock::Get()->Now() - m.capture_monotonic_ns());
    EXPECT_EQ(m.dropped_before(), 0u);
  }
  ctx.TryCancel();
  reader->Finish();
  // 3 s of 50 ms windows: 60 per actor (less what arrived before the first read).
  EXPECT_GE(per_actor["A"], 55);
  EXPECT_GE(per_actor["B"], 55);
  EXPECT_LE(per_actor["A"], 62);
  // Capture to receipt: the sim delivers periods late by design, the monitor reads every 20 ms.
  EXPECT_LT(worst_latency_ns, 500 * kNsPerMs);
}

TEST_F(MonitorTest, TimecodeComesTenTimesASecondAndAdvances) {
  grpc::ClientContext ctx;
  auto reader = stub_->WatchTimecode(&ctx, {});
  v1::TimecodeStatus s;
  int n = 0;
  int64_t last = -1;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2) && reader->Read(&s)) {
    ++n;
    EXPECT_EQ(s.lock(), v1::LOCK_STATE_LOCKED);
    ASSERT_TRUE(s.has_timecode());
    EXPECT_GE(s.timecode().frame(), last);
    last = s.timecode().frame();
  }
  ctx.TryCancel();
  reader->Finish();
  EXPECT_GE(n, 17);
  EXPECT_LE(n, 22);
}

TEST_F(MonitorTest, NothingIsComputedForNobodyAndAWatcherThatLeavesIsForgotten) {
  LiveMonitor* monitor = studio_->monitor();
  ASSERT_NE(monitor, nullptr);
  EXPECT_EQ(monitor->meters().subscribers(), 0u);
  {
    grpc::ClientContext ctx;
    auto reader = stub_->WatchMeters(&ctx, {});
    v1::Meters m;
    ASSERT_TRUE(reader->Read(&m));
    EXPECT_EQ(monitor->meters().subscribers(), 1u);
    ctx.TryCancel();
    while (reader->Read(&m)) {
    }
    reader->Finish();
  }
  for (int i = 0; i < 100 && monitor->meters().subscribers() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(monitor->meters().subscribers(), 0u);
}

}  // namespace
}  // namespace duet
