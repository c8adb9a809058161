// Live Link Face phones against a fake app on loopback: its OSC control through liblo (confirms,
// confirms late, never answers), /Transport file hand-over over TCP (also cut short), golden Live
// Link packets, and a take whose face stream comes from Live Link UDP packets.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <lo/lo.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "asio.hpp"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/monitor.h"
#include "daemon/core/verify.h"
#include "daemon/service/phones.h"
#include "daemon/service/studio_service.h"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"
#include "duet/v1/face.pb.h"
#include "sim/sim_backends.h"
#include "tests/support/fake_afc.h"
#include "tests/support/fake_livelink_app.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using testing::FakeLiveLinkApp;
using testing::kAppDocuments;
using testing::Packet;

const StreamRecord* FindStream(const TakeManifest& m, const std::string& name) {
  for (const StreamRecord& sr : m.streams) {
    if (sr.name == name) return &sr;
  }
  return nullptr;
}

TEST(LiveLinkPacketTest, AGoldenPacketParsesAndMapsByName) {
  const std::string bytes = EncodeLiveLinkPacket(Packet(0x01020304));
  EXPECT_EQ(bytes.size(), 307u);  // 1 + 4+36 + 4+1 + 16 + 1 + 244
  // Big-endian throughout: the frame number's bytes as sent.
  EXPECT_EQ(bytes.substr(46, 4), std::string("\x01\x02\x03\x04", 4));
  auto p = ParseLiveLinkPacket(bytes);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->version, 6);
  EXPECT_EQ(p->subject, "A");
  EXPECT_EQ(p->frame, 0x01020304u);
  EXPECT_EQ(p->rate_num, 60u);
  ASSERT_EQ(p->values.size(), 61u);
  auto w = FaceWeightsFromLiveLink(p->values);
  ASSERT_TRUE(w.ok());
  // Live Link sends JawLeft (15) before JawRight (16); the CSV order has JawRight first.
  EXPECT_STREQ(LiveLinkValueName(15), "JawLeft");
  EXPECT_FLOAT_EQ((*w)[ArkitIndex("JawLeft")], 0.15f);
  EXPECT_FLOAT_EQ((*w)[ArkitIndex("JawRight")], 0.16f);
  EXPECT_FLOAT_EQ((*w)[ArkitIndex("MouthLeft")], 0.21f);
  EXPECT_FLOAT_EQ((*w)[ArkitIndex("TongueOut")], 0.51f);
  EXPECT_FLOAT_EQ((*w)[52], 0.52f);  // HeadYaw
}

TEST(LiveLinkPacketTest, MalformedPacketsAreRefused) {
  const std::string good = EncodeLiveLinkPacket(Packet(1));
  for (size_t cut = 0; cut < good.size(); cut += 7) EXPECT_FALSE(ParseLiveLinkPacket(good.substr(0, cut)).ok()) << cut;
  EXPECT_FALSE(ParseLiveLinkPacket(good + "x").ok());
  std::string huge = good;
  huge[1] = '\x7F';  // a device id of 2 GB
  EXPECT_FALSE(ParseLiveLinkPacket(huge).ok());
  LiveLinkPacket nan = Packet(1);
  nan.values[3] = std::nanf("");
  EXPECT_FALSE(ParseLiveLinkPacket(EncodeLiveLinkPacket(nan)).ok());
  LiveLinkPacket zero = Packet(1);
  zero.rate_den = 0;
  EXPECT_FALSE(ParseLiveLinkPacket(EncodeLiveLinkPacket(zero)).ok());
  LiveLinkPacket few = Packet(1);
  few.values.resize(52);
  auto p = ParseLiveLinkPacket(EncodeLiveLinkPacket(few));
  ASSERT_TRUE(p.ok());
  EXPECT_FALSE(FaceWeightsFromLiveLink(p->values).ok());
}

class PhoneTest : public ::testing::Test {
 protected:
  // `tc_offset_frames`: how far the phone's timecode is from the house's (0: jammed), at 60 fps.
  void Build(int confirm_timeout_ms = 300, const std::string& udid = "", int64_t tc_offset_frames = 0) {
    // The app's take is scene_3 with a CSV and a MOV whatever it streamed (the tests' packets are
    // not the sim's face); a take sets their bytes.
    app_.set_files("", "");
    const std::string json = absl::StrCat(
        R"({"actors": [{"name": "A", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48,
                        "phone": {"osc": "127.0.0.1:)", app_.port(), R"(", "reply_port": 0, "livelink_port": 0,
                                  )", udid.empty() ? "" : absl::StrCat(R"("udid": ")", udid, R"(", )"),
        R"("confirm_timeout_ms": )", confirm_timeout_ms, R"(, "retries": 2}},
                       {"name": "B", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48}]})");
    auto config = ParseStudioConfig(json);
    ASSERT_TRUE(config.ok()) << config.status();
    config->root = dir_.path();
    auto studio = BuildStudio(*config, SystemClock::Get());
    ASSERT_TRUE(studio.ok()) << studio.status();
    studio_ = std::move(*studio);
    ASSERT_TRUE(studio_->Start().ok());
    ASSERT_TRUE(studio_->WaitForLock(5000).ok());
    for (Device* d : studio_->devices()) {
      if (auto* p = dynamic_cast<PhoneDevice*>(d)) phone_ = p;
    }
    ASSERT_NE(phone_, nullptr);
    phones_ = afc_ ? PhoneTakes::Start(studio_.get(), afc_) : PhoneTakes::Start(studio_.get());
    // The phone streams its face at 60 fps, its frame numbers the house timecode's count at 60.
    streaming_ = true;
    streamer_ = std::thread([this, tc_offset_frames] {
      asio::io_context io;
      asio::ip::udp::socket tx(io, asio::ip::udp::v4());
      const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), phone_->livelink_port());
      const auto first = studio_->house().FrameAt(SystemClock::Get()->Now());
      uint32_t frame = static_cast<uint32_t>(first.value_or(0) * 2 + static_cast<double>(tc_offset_frames));
      auto next = std::chrono::steady_clock::now();
      while (streaming_) {
        // The first weight names the frame, so a weight seen anywhere tells which frame it was.
        LiveLinkPacket p = Packet(frame);
        p.values[0] = static_cast<float>(frame++ % 4096) / 4096.f;
        const std::string bytes = EncodeLiveLinkPacket(p);
        tx.send_to(asio::buffer(bytes), to);
        tx.send_to(asio::buffer(std::string("not a packet")), to);
        next += std::chrono::microseconds(16667);
        std::this_thread::sleep_until(next);
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  }
  void TearDown() override {
    streaming_ = false;
    if (streamer_.joinable()) streamer_.join();
    phones_.reset();
    if (studio_) studio_->Shutdown();
  }
  static std::string Csv(int64_t from, int64_t to) { return testing::PhoneCsv(from, to); }
  TakeInfo RunTake(double seconds) {
    EXPECT_TRUE(studio_->Arm({.slate = "scene", .take_number = 3, .overwrite = false, .scenario = {}, .notes = ""}).ok());
    auto take = studio_->StartTake(std::nullopt, 300);
    EXPECT_TRUE(take.ok());
    app_.set_files(Csv(*take->start_frame - 10, *take->start_frame + static_cast<int64_t>(seconds * 30) + 5),
                   std::string(100000, 'm'));
    EXPECT_TRUE(studio_->StopTake({.at_label = std::nullopt, .after_seconds = seconds}).ok());
    auto done = studio_->WaitForTake(take->id, 30000);
    EXPECT_TRUE(done.ok());
    return *done;
  }
  // take.json once the phone records are in (written after the take completes).
  TakeManifest WaitForPhones(const std::string& path) {
    for (int i = 0; i < 300; ++i) {
      auto m = ReadManifest(path);
      if (m.ok() && !m->phones.empty()) return *m;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return ReadManifest(path).value();
  }

  testing::TempDir dir_;
  FakeLiveLinkApp app_;
  std::unique_ptr<Studio> studio_;
  PhoneDevice* phone_ = nullptr;
  std::shared_ptr<PhoneTakes> phones_;
  AfcOpener afc_;  // set before Build for a phone on USB
  std::atomic<bool> streaming_{false};
  std::thread streamer_;
};

TEST_F(PhoneTest, ATakeRecordsOnThePhoneFetchesItsFilesAndTakesTheFaceFromLiveLink) {
  Build();
  const PhoneState s = phone_->state();
  EXPECT_TRUE(s.reachable);
  EXPECT_NEAR(s.battery, 0.81, 1e-6);
  EXPECT_EQ(s.health, "ok");
  EXPECT_GT(s.packets, 50u);
  EXPECT_GT(s.malformed, 50u);
  const TakeInfo done = RunTake(2.0);
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = WaitForPhones(done.path);
  ASSERT_EQ(m.phones.size(), 1u);
  const PhoneRecord& r = m.phones[0];
  EXPECT_EQ(r.actor, "A");
  EXPECT_EQ(r.state, "fetched") << r.detail;
  EXPECT_EQ(r.stop_timecode, "10:00:05:00.000");
  ASSERT_EQ(r.files.size(), 2u);
  EXPECT_EQ(r.files[0].file, "A/phone/scene_3_iPhone.csv");
  EXPECT_EQ(r.files[1].bytes, 100000);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings[0];
  EXPECT_TRUE(std::filesystem::exists(done.path + "/A/phone/scene_3_iPhone.mov"));
  // The app was told the slate and take, and where to answer.
  const auto got = app_.received();
  for (const char* cmd : {"/OSCSetSendTarget", "/Slate", "/Take", "/RecordStart", "/RecordStop", "/Transport", "/BatteryQuery"}) {
    EXPECT_NE(std::find(got.begin(), got.end(), cmd), got.end()) << cmd;
  }
  // A's face came from the phone: one frame per house frame slot, its counter the phone's.
  const StreamRecord* face = FindStream(m, "A/face");
  ASSERT_NE(face, nullptr);
  EXPECT_EQ(face->device_id, "A/phone");
  EXPECT_EQ(face->count + [&] { int64_t g = 0; for (const auto& gr : face->gaps) g += gr.count; return g; }(), 120);
  EXPECT_GE(face->count, 117);
  // Placed by the phone's timecode (it is jammed), not by when the packets came.
  EXPECT_EQ(face->timecode_placed, face->count);
  EXPECT_EQ(face->timecode_refused, 0);
  {
    // Each frame sits on the slot its timecode names: the phone's frame number is the slot.
    const std::string bytes = ReadFileToString(done.path + "/" + face->file).value();
    auto scan = mcap::Scan(bytes);
    ASSERT_TRUE(scan.ok()) << scan.status();
    ASSERT_EQ(static_cast<int64_t>(scan->messages.size()), face->count);
    for (const mcap::Message& msg : scan->messages) {
      v1::FaceWeights w;
      ASSERT_TRUE(w.ParseFromString(std::string(msg.data)));
      EXPECT_EQ(static_cast<int64_t>(w.device_sequence()), w.stream_frame());
    }
  }
  auto verified = VerifyBundle(done.path);
  ASSERT_TRUE(verified.ok());
  EXPECT_TRUE(verified->ok) << (verified->problems.empty() ? "" : verified->problems[0]);
  // A file changed after the fact fails verification.
  std::ofstream(done.path + "/A/phone/scene_3_iPhone.csv", std::ios::app) << "x";
  EXPECT_FALSE(VerifyBundle(done.path)->ok);
}

// A jammed phone whose timecode runs 10 of its frames (5 house frames) ahead of when its packets
// come: the take places its face by the timecode, and so does the console; every face the
// monitor showed during the take is the very frame the take recorded under that house frame.
TEST_F(PhoneTest, TheMonitorAndTheTakePlaceAPhoneFrameUnderTheSameHouseFrame) {
  Build(300, "", 10);
  FanOut<FaceItem>* hub = studio_->monitor()->face("A");
  ASSERT_NE(hub, nullptr);
  auto watched = hub->Subscribe(100000);
  const TakeInfo done = RunTake(2.0);
  hub->Unsubscribe(watched);
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = ReadManifest(done.path).value();
  const StreamRecord* face = FindStream(m, "A/face");
  ASSERT_NE(face, nullptr);
  EXPECT_EQ(face->timecode_placed, face->count);
  std::map<int64_t, v1::FaceWeights> recorded;  // by stream frame
  const std::string bytes = ReadFileToString(done.path + "/" + face->file).value();
  auto scan = mcap::Scan(bytes);
  ASSERT_TRUE(scan.ok()) << scan.status();
  for (const mcap::Message& msg : scan->messages) {
    v1::FaceWeights w;
    ASSERT_TRUE(w.ParseFromString(std::string(msg.data)));
    recorded[w.stream_frame()] = w;
  }
  int compared = 0;
  while (auto item = watched->Pop(nullptr)) {
    const FaceUpdate& u = **item;
    if (u.kind != FaceUpdate::Kind::kWeights) continue;
    auto it = recorded.find(u.stream_frame);
    if (it == recorded.end()) continue;  // outside the take
    ASSERT_TRUE(u.house_frame.has_value());
    EXPECT_EQ(*u.house_frame, it->second.house_frame()) << "stream frame " << u.stream_frame;
    ASSERT_EQ(it->second.weights_size(), static_cast<int>(u.weights.size()));
    for (int i = 0; i < it->second.weights_size(); ++i) {
      ASSERT_EQ(it->second.weights(i), u.weights[static_cast<size_t>(i)]) << "stream frame " << u.stream_frame << " weight " << i;
    }
    ++compared;
  }
  EXPECT_GE(compared, 20);  // 2 s at up to 15 a second
}

TEST_F(PhoneTest, ALateConfirmIsRetriedACutTransferIsRetriedAndACsvOffTheTakeIsAWarning) {
  Build();
  app_.set_confirm(FakeLiveLinkApp::Confirm::kLate);
  app_.set_cut_transfers(1);
  EXPECT_TRUE(studio_->Arm({.slate = "scene", .take_number = 3, .overwrite = false, .scenario = {}, .notes = ""}).ok());
  auto take = studio_->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  // The CSV starts 3 s after the take: the phone was not recording at its start.
  app_.set_files(Csv(*take->start_frame + 90, *take->start_frame + 150), "mov");
  ASSERT_TRUE(studio_->StopTake({.at_label = std::nullopt, .after_seconds = 1.5}).ok());
  auto done = studio_->WaitForTake(take->id, 30000);
  ASSERT_TRUE(done.ok());
  const TakeManifest m = WaitForPhones(done->path);
  ASSERT_EQ(m.phones.size(), 1u);
  EXPECT_EQ(m.phones[0].state, "fetched") << m.phones[0].detail;
  EXPECT_EQ(app_.transfers(), 3);  // the cut transfer, its retry, the MOV
  ASSERT_FALSE(m.phones[0].warnings.empty());
  EXPECT_NE(m.phones[0].warnings[0].find("after the take's start"), std::string::npos) << m.phones[0].warnings[0];
}

TEST_F(PhoneTest, APhoneThatNeverConfirmsIsAFaultOnTheTakeNotABlockedTake) {
  Build();
  app_.set_confirm(FakeLiveLinkApp::Confirm::kNever);
  const auto t0 = std::chrono::steady_clock::now();
  const TakeInfo done = RunTake(1.0);
  EXPECT_EQ(done.state, TakeState::kComplete) << done.failure;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(15));
  const TakeManifest m = WaitForPhones(done.path);
  ASSERT_EQ(m.phones.size(), 1u);
  EXPECT_EQ(m.phones[0].state, "failed");
  EXPECT_NE(m.phones[0].detail.find("did not confirm /RecordStart"), std::string::npos) << m.phones[0].detail;
  EXPECT_EQ(phone_->state().health, "not recording after a start");
  bool degraded = false;
  std::string detail;
  for (const DeviceStatus& d : studio_->Snapshot().devices) {
    if (d.info.id != "A/phone") continue;
    degraded = d.degraded;
    detail = d.detail;
  }
  EXPECT_TRUE(degraded) << detail;
  EXPECT_NE(detail.find("not recording after a start"), std::string::npos) << detail;
}

// A phone below its battery floor streams, but is not ready: the arm says so, and a start that
// waits for readiness gives up naming it (the floor is 0.2 by default).
TEST_F(PhoneTest, APhoneWithALowBatteryIsNotReadyToRoll) {
  app_.set_battery(0.12f);
  Build();
  EXPECT_EQ(phone_->state().health, "battery low");
  auto armed = studio_->Arm({.slate = "low"});
  ASSERT_TRUE(armed.ok()) << armed.status();
  ASSERT_EQ(armed->not_ready.size(), 1u) << NotReadySummary(armed->not_ready);
  EXPECT_EQ(armed->not_ready[0].device_id, "A/phone");
  EXPECT_EQ(armed->not_ready[0].reason, "battery low (battery 12 %)");
  auto start = studio_->StartTake(StartRequest{.when_ready = true, .ready_timeout_ms = 500});
  EXPECT_EQ(start.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(start.status().message().find("A/phone: battery low"), std::string::npos) << start.status();
  ASSERT_TRUE(studio_->AbortTake().ok());
}

// Files the phone could not hand over when the take ended are fetched later through the API
// (`duetctl take fetch-phone ID`), and take.json's record is rewritten.
TEST_F(PhoneTest, FilesNotFetchedAtTheEndOfATakeAreFetchedLaterThroughTheApi) {
  Build();
  app_.set_cut_transfers(1000);  // every transfer ends short, its retries too
  const TakeInfo done = RunTake(1.0);
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest before = WaitForPhones(done.path);
  ASSERT_EQ(before.phones.size(), 1u);
  EXPECT_NE(before.phones[0].state, "fetched");

  StudioService service(studio_.get());
  grpc::ServerBuilder builder;
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  auto stub = v1::Studio::NewStub(server->InProcessChannel({}));
  v1::FetchPhoneFilesRequest req;
  req.set_id(done.id);
  {
    grpc::ClientContext ctx;
    v1::FetchPhoneFilesResponse r;
    EXPECT_EQ(stub->FetchPhoneFiles(&ctx, req, &r).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
  service.SetPhones(phones_);
  app_.set_cut_transfers(0);
  grpc::ClientContext ctx;
  v1::FetchPhoneFilesResponse r;
  ASSERT_TRUE(stub->FetchPhoneFiles(&ctx, req, &r).ok());
  ASSERT_EQ(r.phones_size(), 1);
  EXPECT_EQ(r.phones(0).actor(), "A");
  EXPECT_EQ(r.phones(0).state(), "fetched") << r.phones(0).detail();
  ASSERT_EQ(r.phones(0).files_size(), 2);
  for (const v1::PhoneFile& f : r.phones(0).files()) {
    EXPECT_TRUE(std::filesystem::exists(done.path + "/" + f.file())) << f.file();
    EXPECT_EQ(f.sha256().size(), 64u);
  }
  const TakeManifest after = ReadManifest(done.path).value();
  EXPECT_EQ(after.phones[0].state, "fetched");
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);
  grpc::ClientContext unknown_ctx;
  req.set_id("2026-01-01/none_001");
  EXPECT_EQ(stub->FetchPhoneFiles(&unknown_ctx, req, &r).error_code(), grpc::StatusCode::NOT_FOUND);
  server->Shutdown();
}

// A phone configured by UDID hands its files over USB (house_arrest + AFC, here a fake AFC tree):
// a read cut short is retried, nothing goes over /Transport, and take.json says how they came.
TEST_F(PhoneTest, APhoneOnUsbHandsItsFilesOverAfcAndACutReadIsRetried) {
  testing::TempDir docs;
  testing::FakeAfcTree tree(docs.path());
  afc_ = tree.Opener("00008101-000A1B2C3D4E", "com.epicgames.LiveLinkFace");
  Build(300, "00008101-000A1B2C3D4E");
  tree.CutNextReads(1);
  EXPECT_TRUE(studio_->Arm({.slate = "scene", .take_number = 3}).ok());
  auto take = studio_->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  const std::string csv = Csv(*take->start_frame - 10, *take->start_frame + 40);
  tree.Put("scene_3/scene_3_iPhone.csv", csv);
  tree.Put("scene_3/scene_3_iPhone.mov", std::string(300000, 'v'));
  ASSERT_TRUE(studio_->StopTake({.after_seconds = 1.0}).ok());
  const TakeInfo done = studio_->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = WaitForPhones(done.path);
  ASSERT_EQ(m.phones.size(), 1u);
  const PhoneRecord& r = m.phones[0];
  EXPECT_EQ(r.state, "fetched") << r.detail;
  ASSERT_EQ(r.files.size(), 2u);
  for (const PhoneFileRecord& f : r.files) EXPECT_EQ(f.via, "usb") << f.file;
  EXPECT_EQ(r.files[0].bytes, static_cast<int64_t>(csv.size()));
  EXPECT_EQ(r.files[1].bytes, 300000);
  EXPECT_EQ(ReadFileToString(done.path + "/" + r.files[0].file).value(), csv);
  EXPECT_EQ(tree.opens(), 3);        // the cut CSV, its retry, the MOV
  EXPECT_EQ(app_.transfers(), 0);    // nothing over the network
  EXPECT_FALSE(std::filesystem::exists(done.path + "/" + r.files[0].file + ".part"));
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);
}

// A phone configured by UDID that is not on USB (unplugged, not trusted) still hands its files
// over the network, and the take says why they did not come over USB.
TEST_F(PhoneTest, APhoneOffUsbFallsBackToTheNetworkAndSaysSo) {
  testing::TempDir docs;
  testing::FakeAfcTree tree(docs.path());
  afc_ = tree.Opener("another-phone", "com.epicgames.LiveLinkFace");
  Build(300, "00008101-000A1B2C3D4E");
  const TakeInfo done = RunTake(1.0);
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = WaitForPhones(done.path);
  ASSERT_EQ(m.phones.size(), 1u);
  EXPECT_EQ(m.phones[0].state, "fetched") << m.phones[0].detail;
  for (const PhoneFileRecord& f : m.phones[0].files) EXPECT_EQ(f.via, "network") << f.file;
  ASSERT_FALSE(m.phones[0].warnings.empty());
  EXPECT_NE(m.phones[0].warnings[0].find("USB: phone 00008101-000A1B2C3D4E is not attached"), std::string::npos)
      << m.phones[0].warnings[0];
  EXPECT_EQ(app_.transfers(), 2);
}

TEST(LiveLinkAfcTest, PathsMapIntoTheAppsDocumentsAndNeverOutOfThem) {
  EXPECT_EQ(DocumentsPathOf(kAppDocuments + "/scene_3/a.csv"), "/scene_3/a.csv");
  EXPECT_EQ(DocumentsPathOf("scene_3/a.csv"), "/scene_3/a.csv");
  EXPECT_EQ(DocumentsPathOf("/scene_3/a.csv"), "/scene_3/a.csv");
  testing::TempDir docs, out;
  testing::FakeAfcTree tree(docs.path());
  tree.Put("a.csv", "abc");
  auto session = tree.Opener("u", "app")("u", "app");
  ASSERT_TRUE(session.ok());
  EXPECT_EQ(FetchOverAfc(session->get(), kAppDocuments + "/../../etc/passwd", out.File("x")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FetchOverAfc(session->get(), "/missing.csv", out.File("x")).status().code(), absl::StatusCode::kNotFound);
  tree.CutNextReads(1);
  auto cut = FetchOverAfc(session->get(), "/a.csv", out.File("a"));
  EXPECT_EQ(cut.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(cut.status().message().find("1 of 3 bytes"), std::string::npos) << cut.status();
  EXPECT_FALSE(std::filesystem::exists(out.File("a")));
  EXPECT_FALSE(std::filesystem::exists(out.File("a") + ".part"));
  EXPECT_EQ(FetchOverAfc(session->get(), "/a.csv", out.File("a")).value(), 3);
  EXPECT_EQ(ReadFileToString(out.File("a")).value(), "abc");
}

// A phone whose timecode is not the house's (not jammed: an hour off) is placed by its clock fit
// instead, and take.json counts the frames whose timecode was refused.
TEST_F(PhoneTest, AFaceOffHouseTimecodeIsPlacedByArrivalAndCounted) {
  Build(300, "", 60 * 3600);
  const TakeInfo done = RunTake(2.0);
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = ReadManifest(done.path).value();
  const StreamRecord* face = FindStream(m, "A/face");
  ASSERT_NE(face, nullptr);
  EXPECT_GE(face->count, 117);
  EXPECT_EQ(face->count + [&] { int64_t g = 0; for (const auto& gr : face->gaps) g += gr.count; return g; }(), 120);
  EXPECT_EQ(face->timecode_placed, 0);
  EXPECT_EQ(face->timecode_refused, face->count);
}


// The simulated studio's phone (`phone.backend: "sim"`): the sim's Live Link Face app streams
// Live Link packets over UDP to the real livelink receiver, answers its OSC commands and hands
// over the CSV it recorded. The take's face is the sim's face at the frame its timecode names.
TEST(SimPhoneTest, TheSimulatedPhoneStreamsLiveLinkToTheRealReceiverAndHandsOverItsCsv) {
  testing::TempDir dir;
  auto config = ParseStudioConfig(R"({"actors": [
      {"name": "A", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48, "phone": {"backend": "sim"}},
      {"name": "B", "color_width": 512, "color_height": 64, "depth_width": 64, "depth_height": 48}]})");
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = dir.path();
  FamilyStates families;
  auto built = BuildStudio(*config, SystemClock::Get(), &families);
  ASSERT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  const std::shared_ptr<sim::SimWorld> world = sim::WorldIn(families);
  ASSERT_NE(world, nullptr);
  ASSERT_TRUE(studio->Start().ok());
  ASSERT_TRUE(studio->WaitForLock(5000).ok());
  PhoneDevice* phone = nullptr;
  std::set<std::string> ids;
  for (Device* d : studio->devices()) {
    ids.insert(d->info().id);
    if (auto* p = dynamic_cast<PhoneDevice*>(d)) phone = p;
  }
  ASSERT_NE(phone, nullptr);
  EXPECT_EQ(phone->info().backend, "livelink");
  // A's face is the phone's alone: the sim rig brings no face tracker beside it.
  EXPECT_TRUE(ids.count("A/phone-sim") && ids.count("B/face") && !ids.count("A/face")) << ids.size();
  auto phones = PhoneTakes::Start(studio.get());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the battery poll, the stream
  const PhoneState state = phone->state();
  EXPECT_TRUE(state.reachable);
  EXPECT_EQ(state.health, "ok");
  EXPECT_GT(state.packets, 50u);
  EXPECT_EQ(state.malformed, 0u);

  ASSERT_TRUE(studio->Arm({.slate = "sim", .take_number = 4}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_TRUE(studio->StopTake({.after_seconds = 2.0}).ok());
  const TakeInfo done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  TakeManifest m = ReadManifest(done.path).value();
  for (int i = 0; i < 300 && m.phones.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    m = ReadManifest(done.path).value();
  }
  ASSERT_EQ(m.phones.size(), 1u);
  const PhoneRecord& r = m.phones[0];
  EXPECT_EQ(r.state, "fetched") << r.detail;
  // The CSV of what it streamed while recording (the simulated phone films no reference video).
  ASSERT_EQ(r.files.size(), 1u);
  EXPECT_EQ(r.files[0].file, "A/phone/sim_4_iPhone.csv");
  auto csv = ReadPhoneCsv(done.path + "/" + r.files[0].file);
  ASSERT_TRUE(csv.ok()) << csv.status();
  EXPECT_EQ(csv->columns, 63);  // Timecode, BlendShapeCount, 61 values
  EXPECT_GE(csv->rows, 110);    // from the start command to the stop frame, at 60 rows a second
  EXPECT_TRUE(r.warnings.empty()) << r.warnings[0];

  // The face: every slot once, each placed by the phone's timecode, each the sim's face at the
  // true time of the frame it names.
  const StreamRecord* face = FindStream(m, "A/face");
  ASSERT_NE(face, nullptr);
  EXPECT_EQ(face->device_id, "A/phone");
  int64_t gaps = 0;
  for (const GapRecord& g : face->gaps) gaps += g.count;
  EXPECT_EQ(face->count + gaps, 120);
  EXPECT_GE(face->count, 118);
  EXPECT_EQ(face->timecode_placed, face->count);
  const std::string bytes = ReadFileToString(done.path + "/" + face->file).value();
  auto scan = mcap::Scan(bytes);
  ASSERT_TRUE(scan.ok()) << scan.status();
  ASSERT_EQ(static_cast<int64_t>(scan->messages.size()), face->count);
  const double pitch = sim::SettingsIn(config->families).actors[0].voice_pitch_hz;
  for (const mcap::Message& msg : scan->messages) {
    v1::FaceWeights w;
    ASSERT_TRUE(w.ParseFromString(std::string(msg.data)));
    const int64_t k = w.stream_frame();  // since midnight, at 60 fps on a 30 fps house
    EXPECT_GE(k, *take->start_frame * 2);
    EXPECT_LT(k, (*take->start_frame + 60) * 2);
    EXPECT_EQ(static_cast<int64_t>(w.device_sequence()), k);
    const std::vector<float> truth = sim::FaceWeights(*world, 0, pitch, world->TrueTimeOfHouseFrame(static_cast<double>(k) / 2));
    ASSERT_EQ(w.weights_size(), static_cast<int>(truth.size()));
    for (int i = 0; i < w.weights_size(); ++i) EXPECT_FLOAT_EQ(w.weights(i), truth[static_cast<size_t>(i)]) << "value " << i;
  }
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);
  phones.reset();
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
