// duet.v1.Studio over an in-process channel, on a simulated studio.

#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "daemon/service/studio_service.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

class StudioServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    studio_ = testing::StartLockedStudio(testing::SmallStudioConfig(dir_.path()));
    ASSERT_NE(studio_, nullptr);
    service_ = std::make_unique<StudioService>(studio_.get());
    grpc::ServerBuilder builder;
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    stub_ = v1::Studio::NewStub(server_->InProcessChannel({}));
  }
  void TearDown() override {
    studio_->Shutdown();
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  }

  grpc::Status Arm(const std::string& slate, v1::Take* out, uint32_t number = 0, bool overwrite = false) {
    grpc::ClientContext ctx;
    v1::ArmTakeRequest req;
    req.set_slate(slate);
    req.set_take_number(number);
    req.set_overwrite(overwrite);
    (*req.mutable_scenario())["emotion"] = "happy";
    return stub_->ArmTake(&ctx, req, out);
  }

  size_t FilesUnderRoot() const {
    size_t n = 0;
    for (auto it = fs::recursive_directory_iterator(dir_.path()); it != fs::recursive_directory_iterator(); ++it) ++n;
    return n;
  }

  testing::TempDir dir_;
  std::unique_ptr<Studio> studio_;
  std::unique_ptr<StudioService> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::Studio::Stub> stub_;
};

TEST_F(StudioServiceTest, StatusReportsLockDevicesAndDisk) {
  grpc::ClientContext ctx;
  v1::StudioStatus st;
  ASSERT_TRUE(stub_->GetStatus(&ctx, {}, &st).ok());
  EXPECT_EQ(st.lock(), v1::LOCK_STATE_LOCKED);
  EXPECT_EQ(st.house_timecode().rate().num(), 30);
  EXPECT_EQ(st.house_timecode().label().size(), 11u);
  EXPECT_GT(st.disk().free_bytes(), 0u);
  EXPECT_FALSE(st.has_current_take());
  std::set<std::string> ids;
  for (const auto& d : st.devices()) {
    ids.insert(d.id());
    EXPECT_EQ(d.health(), v1::DEVICE_HEALTH_OK) << d.id() << ": " << d.detail();
  }
  EXPECT_TRUE(ids.count("A/rig") && ids.count("B/rig") && ids.count("mocap") && ids.count("house-tc"));
}

TEST_F(StudioServiceTest, UnsafeSlatesAreRefusedAndWriteNothing) {
  const size_t before = FilesUnderRoot();
  const std::vector<std::string> bad_slates = {"../x", "a/b", "..", "", ".hidden", "x\ny", "a\\b",
                                               std::string(65, 'a')};
  for (const std::string& bad : bad_slates) {
    v1::Take t;
    EXPECT_EQ(Arm(bad, &t).error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
  }
  EXPECT_EQ(FilesUnderRoot(), before);
}

TEST_F(StudioServiceTest, TakeNumbersIncrementAndCollisionsAreRefused) {
  v1::Take t1, t2, t3;
  ASSERT_TRUE(Arm("scene1", &t1).ok());
  EXPECT_EQ(t1.take_number(), 1u);
  EXPECT_EQ(t1.state(), v1::TAKE_STATE_ARMED);
  // A second arm while armed is the wrong state.
  EXPECT_EQ(Arm("scene1", &t2).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  {
    grpc::ClientContext ctx;
    v1::Take out;
    ASSERT_TRUE(stub_->AbortTake(&ctx, {}, &out).ok());
    EXPECT_EQ(out.state(), v1::TAKE_STATE_ABORTED);
  }
  ASSERT_TRUE(Arm("scene1", &t2).ok());
  EXPECT_EQ(t2.take_number(), 2u);
  { grpc::ClientContext ctx; v1::Take out; ASSERT_TRUE(stub_->AbortTake(&ctx, {}, &out).ok()); }
  EXPECT_EQ(Arm("scene1", &t3, 1).error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_TRUE(Arm("scene1", &t3, 1, /*overwrite=*/true).ok());
  EXPECT_EQ(t3.id(), t1.id());
}

TEST_F(StudioServiceTest, CommandsInTheWrongStateAreFailedPrecondition) {
  grpc::ClientContext c1, c2, c3;
  v1::Take out;
  EXPECT_EQ(stub_->StartTake(&c1, {}, &out).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(stub_->StopTake(&c2, {}, &out).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(stub_->AbortTake(&c3, {}, &out).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(StudioServiceTest, BadTimecodesAreInvalidArgument) {
  v1::Take t;
  ASSERT_TRUE(Arm("tc", &t).ok());
  grpc::ClientContext ctx;
  v1::StartTakeRequest req;
  req.mutable_at()->set_label("25:61:00:00");
  v1::Take out;
  const grpc::Status s = stub_->StartTake(&ctx, req, &out);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("25:61:00:00"), std::string::npos);
  grpc::ClientContext ctx2;
  // Six hours ago: long before the pre-roll (whatever the time of day the test runs at).
  const int64_t now = static_cast<int64_t>(*studio_->house().FrameAt(SystemClock::Get()->Now()));
  const int64_t day = studio_->house().rate().frames_per_day();
  const int64_t six_hours_ago = ((now - 6 * 3600 * 30) % day + day) % day;
  req.mutable_at()->set_label(Timecode::FromFrames(six_hours_ago, studio_->house().rate()).value().ToString());
  EXPECT_EQ(stub_->StartTake(&ctx2, req, &out).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // Six hours ahead: refused too, rather than holding the studio until then.
  grpc::ClientContext ctx3;
  req.mutable_at()->set_label(Timecode::FromFrames((now + 6 * 3600 * 30) % day, studio_->house().rate()).value().ToString());
  const grpc::Status ahead = stub_->StartTake(&ctx3, req, &out);
  EXPECT_EQ(ahead.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(ahead.error_message().find("min ahead"), std::string::npos) << ahead.error_message();
}

// Finding 2 of the commands issue, for clients other than duetctl: after_seconds 0 or below, or
// after_frames 0, is INVALID_ARGUMENT (proto3 `optional`: a zero is not "unset"), as is a stop
// that names two ways; the take keeps recording.
TEST_F(StudioServiceTest, AStopAfterZeroOrNegativeOrTwoWaysIsInvalidArgument) {
  v1::Take t;
  ASSERT_TRUE(Arm("after", &t).ok());
  {
    grpc::ClientContext ctx;
    v1::StartTakeRequest req;
    req.set_lead_ms(300);
    ASSERT_TRUE(stub_->StartTake(&ctx, req, &t).ok());
  }
  const auto stop = [&](const v1::StopTakeRequest& req) {
    grpc::ClientContext ctx;
    v1::Take out;
    return stub_->StopTake(&ctx, req, &out);
  };
  for (double bad : {0.0, -1.0, -1e9}) {
    v1::StopTakeRequest req;
    req.set_after_seconds(bad);
    const grpc::Status s = stop(req);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(s.error_message().find("positive"), std::string::npos) << s.error_message();
  }
  v1::StopTakeRequest frames;
  frames.set_after_frames(0);
  EXPECT_EQ(stop(frames).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::StopTakeRequest two;
  two.set_after_seconds(2);
  two.set_now(true);
  EXPECT_EQ(stop(two).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::StopTakeRequest far;
  far.set_after_seconds(5 * 3600);
  EXPECT_EQ(stop(far).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(studio_->Snapshot().current_take->state, TakeState::kRecording);
  v1::StopTakeRequest ok;
  ok.set_after_frames(30);
  ASSERT_TRUE(stop(ok).ok());
  auto done = studio_->WaitForTake(t.id(), 20000);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state, TakeState::kComplete);
  EXPECT_EQ(*done->stop_frame - *done->start_frame, 30);
}

TEST_F(StudioServiceTest, RecordVerifyAndWatchATake) {
  grpc::ClientContext watch_ctx;
  auto reader = stub_->WatchEvents(&watch_ctx, {});
  v1::Take t;
  ASSERT_TRUE(Arm("watched", &t).ok());
  {
    grpc::ClientContext ctx;
    v1::StartTakeRequest req;
    req.set_lead_ms(300);
    ASSERT_TRUE(stub_->StartTake(&ctx, req, &t).ok());
    EXPECT_EQ(t.state(), v1::TAKE_STATE_RECORDING);
  }
  {
    grpc::ClientContext ctx;
    v1::StopTakeRequest req;
    req.set_after_seconds(1.0);
    ASSERT_TRUE(stub_->StopTake(&ctx, req, &t).ok());
    EXPECT_EQ(t.stop().frame() - t.start().frame(), 30);
  }
  std::vector<v1::TakeState> seen;
  v1::Event e;
  while (reader->Read(&e)) {
    if (e.has_take_changed() && e.take_changed().id() == t.id()) {
      seen.push_back(e.take_changed().state());
      if (e.take_changed().state() == v1::TAKE_STATE_COMPLETE) break;
    }
  }
  watch_ctx.TryCancel();
  const std::vector<v1::TakeState> want = {v1::TAKE_STATE_ARMED, v1::TAKE_STATE_RECORDING,
                                           v1::TAKE_STATE_STOPPING, v1::TAKE_STATE_FINALIZING,
                                           v1::TAKE_STATE_COMPLETE};
  EXPECT_EQ(seen, want);
  {
    grpc::ClientContext ctx;
    v1::VerifyTakeRequest req;
    req.set_id(t.id());
    v1::VerifyTakeResponse r;
    ASSERT_TRUE(stub_->VerifyTake(&ctx, req, &r).ok());
    EXPECT_TRUE(r.ok()) << (r.problems_size() ? r.problems(0) : "");
    EXPECT_GE(r.checked_size(), 11);
  }
  {
    grpc::ClientContext ctx;
    v1::ListTakesResponse r;
    ASSERT_TRUE(stub_->ListTakes(&ctx, {}, &r).ok());
    ASSERT_EQ(r.takes_size(), 1);
    EXPECT_EQ(r.takes(0).state(), v1::TAKE_STATE_COMPLETE);
    EXPECT_EQ(r.takes(0).scenario().at("emotion"), "happy");
  }
  {
    grpc::ClientContext ctx;
    v1::GetTakeRequest req;
    req.set_id("../../etc");
    v1::TakeDetail d;
    EXPECT_EQ(stub_->GetTake(&ctx, req, &d).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
}

// Ready to roll over the API: readiness, a start that waits for its devices and answers with
// each device's first frame, and a repeated request id answered, not acted on twice.
TEST_F(StudioServiceTest, ReadinessRequestIdsAndFirstFramesOverTheApi) {
  {
    grpc::ClientContext ctx;
    v1::ReadinessResponse r;
    ASSERT_TRUE(stub_->GetReadiness(&ctx, {}, &r).ok());
    EXPECT_TRUE(r.ready());
    std::set<std::string> ids;
    for (const auto& d : r.devices()) {
      ids.insert(d.device_id());
      EXPECT_TRUE(d.ready()) << d.device_id() << ": " << d.reason();
    }
    // mocap-sim: the simulated Vicon system sending the mocap stream (a device without streams);
    // each actor's rig (V4L2), microphones (ALSA) and face tracker.
    EXPECT_EQ(ids, (std::set<std::string>{"house-tc", "A/rig", "A/mics", "A/face", "B/rig", "B/mics", "B/face", "mocap",
                                          "mocap-sim"}));
  }
  v1::Take armed, again;
  {
    grpc::ClientContext ctx;
    v1::ArmTakeRequest req;
    req.set_slate("auto");
    req.set_request_id("ci-run-7/arm");
    ASSERT_TRUE(stub_->ArmTake(&ctx, req, &armed).ok());
    EXPECT_EQ(armed.not_ready_size(), 0);
    grpc::ClientContext ctx2;
    ASSERT_TRUE(stub_->ArmTake(&ctx2, req, &again).ok());
    EXPECT_EQ(again.id(), armed.id());
  }
  v1::Take started;
  {
    grpc::ClientContext ctx;
    v1::StartTakeRequest req;
    req.set_lead_ms(300);
    req.set_when_ready(true);
    req.set_wait_first_frames(true);
    req.set_request_id("ci-run-7/start");
    ASSERT_TRUE(stub_->StartTake(&ctx, req, &started).ok());
    ASSERT_EQ(started.device_starts_size(), 7);  // each actor's rig, mics and face, and the mocap
    for (const auto& d : started.device_starts()) {
      ASSERT_TRUE(d.has_first()) << d.device_id();
      EXPECT_EQ(d.first().frame(), started.start().frame()) << d.device_id();
      EXPECT_EQ(d.first().label(), started.start().label());
      EXPECT_EQ(d.late_frames(), 0);
      EXPECT_GE(d.streams_size(), 1);
    }
    grpc::ClientContext ctx2;
    v1::Take repeat;
    ASSERT_TRUE(stub_->StartTake(&ctx2, req, &repeat).ok());
    EXPECT_EQ(repeat.start().frame(), started.start().frame());
    EXPECT_EQ(repeat.device_starts_size(), 7);
  }
  {
    grpc::ClientContext ctx;
    v1::StopTakeRequest req;
    req.set_after_seconds(3.0);  // ahead of every writer after a start that waited for first frames
    req.set_request_id("ci-run-7/arm");  // an id already used for another command
    v1::Take t;
    EXPECT_EQ(stub_->StopTake(&ctx, req, &t).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    grpc::ClientContext ctx2;
    req.set_request_id("ci-run-7/stop");
    ASSERT_TRUE(stub_->StopTake(&ctx2, req, &t).ok());
  }
  ASSERT_EQ(studio_->WaitForTake(armed.id(), 30000)->state, TakeState::kComplete);
}

}  // namespace
}  // namespace duet
