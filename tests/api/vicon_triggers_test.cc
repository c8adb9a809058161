// The Vicon capture trigger against a simulated studio, both ways, on loopback UDP. The "Vicon
// system" is a plain UDP socket in the test.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "asio.hpp"
#include "daemon/service/vicon_triggers.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

class FakeVicon {
 public:
  FakeVicon() : socket_(io_, asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), 0)) {
    socket_.non_blocking(true);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(socket_.local_endpoint().port()); }
  void SendTo(uint16_t port, ViconTrigger t) {
    const std::string bytes = FormatViconTrigger(t).value();
    socket_.send_to(asio::buffer(bytes), asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  }
  // The next trigger within `ms`, or nullopt.
  std::optional<ViconTrigger> Receive(int ms) {
    std::array<char, 2048> buf{};
    for (int i = 0; i < ms / 5; ++i) {
      asio::error_code ec;
      const size_t n = socket_.receive(asio::buffer(buf), 0, ec);
      if (!ec) {
        auto t = ParseViconTrigger(std::string_view(buf.data(), n));
        EXPECT_TRUE(t.ok()) << t.status();
        if (t.ok()) return *t;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::nullopt;
  }

 private:
  asio::io_context io_;
  asio::ip::udp::socket socket_;
};

class ViconTriggersTest : public ::testing::Test {
 protected:
  void SetUp() override {
    studio_ = testing::StartLockedStudio(testing::SmallStudioConfig(dir_.path()));
    ASSERT_NE(studio_, nullptr);
    ViconTriggerConfig config;
    config.send = {vicon_.address()};
    config.listen = "127.0.0.1:0";
    config.database_path = "D:/Shogun/Day1";
    auto t = ViconTriggers::Start(studio_.get(), config, SystemClock::Get());
    ASSERT_TRUE(t.ok()) << t.status();
    triggers_ = std::move(*t);
  }
  void TearDown() override {
    triggers_.reset();
    if (studio_) studio_->Shutdown();
  }
  double Now() const { return *studio_->house().FrameAt(SystemClock::Get()->Now()); }
  std::optional<TakeInfo> Current() const { return studio_->Snapshot().current_take; }
  bool WaitState(TakeState s, int ms) {
    for (int i = 0; i < ms / 10; ++i) {
      auto c = Current();
      if (c && c->state == s) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }

  testing::TempDir dir_;
  std::unique_ptr<Studio> studio_;
  FakeVicon vicon_;
  std::unique_ptr<ViconTriggers> triggers_;
};

TEST_F(ViconTriggersTest, ACaptureStartFromViconStartsATakeOnItsDelayAndItsStopStopsIt) {
  ViconTrigger start;
  start.name = "ROM A/01";
  start.delay_ms = 300;
  start.packet_id = 5;
  const double sent_at = Now();
  vicon_.SendTo(triggers_->listen_port(), start);
  ASSERT_TRUE(WaitState(TakeState::kRecording, 2000));
  TakeInfo take = *Current();
  EXPECT_EQ(take.slate, "ROM A_01");  // '/' cannot be in a slate
  // The first frame at or after arrival + 300 ms (9 frames at 30 fps).
  EXPECT_NEAR(static_cast<double>(*take.start_frame), sent_at + 9, 1.5);
  // A repeat of the same packet (another network path) does nothing, and nothing is echoed
  // back to the Vicon system that started the take.
  vicon_.SendTo(triggers_->listen_port(), start);
  EXPECT_FALSE(vicon_.Receive(400).has_value());
  EXPECT_EQ(triggers_->stats().duplicates, 1u);
  EXPECT_EQ(triggers_->counts().refused, 0u);

  ViconTrigger stop;
  stop.type = ViconTrigger::Type::kStop;
  stop.result = "SUCCESS";
  stop.name = start.name;
  stop.delay_ms = 100;
  stop.packet_id = 6;
  const double stop_sent = Now();
  vicon_.SendTo(triggers_->listen_port(), stop);
  auto done = studio_->WaitForTake(take.id, 20000);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state, TakeState::kComplete) << done->failure;
  EXPECT_NEAR(static_cast<double>(*done->stop_frame), stop_sent + 3, 1.5);
  EXPECT_FALSE(vicon_.Receive(200).has_value());
  EXPECT_EQ(triggers_->counts().takes_started, 1u);
  EXPECT_EQ(triggers_->counts().takes_stopped, 1u);
}

TEST_F(ViconTriggersTest, ATakeStartedHereStartsAndStopsVicon) {
  ArmRequest arm;
  arm.slate = "dialogue";
  arm.notes = "first pass";
  arm.scenario["emotion"] = "happy";
  ASSERT_TRUE(studio_->Arm(arm).ok());
  auto take = studio_->StartTake(std::nullopt, 500);
  ASSERT_TRUE(take.ok());
  auto start = vicon_.Receive(2000);
  ASSERT_TRUE(start.has_value());
  EXPECT_EQ(start->type, ViconTrigger::Type::kStart);
  EXPECT_EQ(start->name, take->id);
  EXPECT_EQ(start->notes, "first pass");
  EXPECT_EQ(start->description, "emotion=happy");
  EXPECT_EQ(start->database_path, "D:/Shogun/Day1");
  // Delay: the lead left until the start frame when it was sent.
  EXPECT_GT(start->delay_ms, 250);
  EXPECT_LE(start->delay_ms, 560);
  ASSERT_TRUE(studio_->StopTake({.at_label = std::nullopt, .after_seconds = 1.0}).ok());
  auto stop = vicon_.Receive(3000);
  ASSERT_TRUE(stop.has_value());
  EXPECT_EQ(stop->type, ViconTrigger::Type::kStop);
  EXPECT_EQ(stop->result, "SUCCESS");
  EXPECT_GT(stop->packet_id, start->packet_id);
  ASSERT_TRUE(studio_->WaitForTake(take->id, 20000).ok());
  EXPECT_FALSE(vicon_.Receive(300).has_value());  // one stop per take

  // An aborted take cancels the capture on the Vicon side.
  ASSERT_TRUE(studio_->Arm({.slate = "aborted", .take_number = 0, .overwrite = false, .scenario = {}, .notes = ""}).ok());
  auto second = studio_->StartTake(std::nullopt, 200);
  ASSERT_TRUE(second.ok());
  ASSERT_TRUE(vicon_.Receive(2000).has_value());
  ASSERT_TRUE(studio_->AbortTake().ok());
  auto cancel = vicon_.Receive(2000);
  ASSERT_TRUE(cancel.has_value());
  EXPECT_EQ(cancel->result, "CANCEL");
  EXPECT_EQ(cancel->name, second->id);
}

TEST_F(ViconTriggersTest, AStartWhileATakeRecordsIsRefusedAndCounted) {
  ASSERT_TRUE(studio_->Arm({.slate = "busy", .take_number = 0, .overwrite = false, .scenario = {}, .notes = ""}).ok());
  auto take = studio_->StartTake(std::nullopt, 100);
  ASSERT_TRUE(take.ok());
  ASSERT_TRUE(vicon_.Receive(2000).has_value());
  ViconTrigger start;
  start.name = "other";
  start.packet_id = 99;
  vicon_.SendTo(triggers_->listen_port(), start);
  for (int i = 0; i < 100 && triggers_->counts().refused == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(triggers_->counts().refused, 1u);
  EXPECT_EQ(Current()->id, take->id);
  EXPECT_EQ(Current()->state, TakeState::kRecording);
}

// A trigger that reached no Vicon system makes the studio not ready. Here the endpoint listens on
// loopback while its peer is on another network (a real misconfiguration): the kernel refuses
// every datagram to the peer (EINVAL), so the send fails for real.
TEST(ViconTriggerReadinessTest, ATriggerThatReachedNoPeerIsNotReady) {
  testing::TempDir dir;
  auto studio = testing::StartLockedStudio(testing::SmallStudioConfig(dir.path()));
  ASSERT_NE(studio, nullptr);
  ViconTriggerConfig config;
  config.send = {"198.51.100.7:30"};
  config.listen = "127.0.0.1:0";
  auto triggers = ViconTriggers::Start(studio.get(), config, SystemClock::Get());
  ASSERT_TRUE(triggers.ok()) << triggers.status();
  auto entry = [&]() -> std::optional<DeviceReadiness> {
    for (const DeviceReadiness& r : studio->Readiness()) {
      if (r.device_id == ViconTriggers::kReadinessId) return r;
    }
    return std::nullopt;
  };
  ASSERT_TRUE(entry().has_value());
  EXPECT_TRUE(entry()->ready) << entry()->reason;
  ASSERT_TRUE(studio->Arm({.slate = "unreached"}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  bool refused = false;
  for (int i = 0; i < 200 && !refused; ++i) {
    refused = !entry()->ready;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(refused);
  EXPECT_NE(entry()->reason.find("reached no Vicon system"), std::string::npos) << entry()->reason;
  ASSERT_TRUE(studio->AbortTake().ok());
  triggers->reset();
  // Gone with the triggers.
  EXPECT_FALSE(entry().has_value());
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
