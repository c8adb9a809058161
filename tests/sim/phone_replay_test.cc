// Replay of a Live Link Face phone: a take whose actor A wears a phone (the fake app on loopback:
// OSC confirms through liblo, Live Link packets over UDP, files over /Transport), recorded with
// every seam logged, replays from its log through the same parsing (the packet parser, liblo's
// decoder, the confirm matching) to the same files and the same phone record, without a socket
// and without sending the phone anything; the phone's files come from the original bundle.

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "asio.hpp"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "daemon/replay/original_phone_files.h"
#include "daemon/replay/replay.h"
#include "daemon/service/phones.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/fake_livelink_app.h"
#include "tests/support/service_take.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;
using testing::FakeLiveLinkApp;

struct Recorded {
  TakeInfo take;
  TakeManifest manifest;
  size_t sent_to_app = 0;  // OSC messages the app had received when the take was done
};

// Records a 2 s take with a phone on A through the Studio service, the phone answering as
// `confirm` says; waits for the phone's record in take.json.
Recorded RecordPhoneTake(FakeLiveLinkApp* app, FakeLiveLinkApp::Confirm confirm, const std::string& root) {
  Recorded out;
  app->set_confirm(confirm);
  auto config = ParseStudioConfig(absl::StrCat(
      R"({"device_log": {"enabled": true, "preroll_s": 60}, "actors": [
          {"name": "A", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48,
           "phone": {"osc": "127.0.0.1:)", app->port(), R"(", "reply_port": 0, "livelink_port": 0,
                     "confirm_timeout_ms": 300, "retries": 2}},
          {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}]})"));
  EXPECT_TRUE(config.ok()) << config.status();
  config->root = root;
  auto built = BuildStudio(*config, SystemClock::Get());
  EXPECT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  EXPECT_TRUE(studio->Start().ok());
  EXPECT_TRUE(studio->WaitForLock(5000).ok());
  PhoneDevice* phone = nullptr;
  for (Device* d : studio->devices()) {
    if (auto* p = dynamic_cast<PhoneDevice*>(d)) phone = p;
  }
  EXPECT_NE(phone, nullptr);
  std::unique_ptr<PhoneTakes> phones = PhoneTakes::Start(studio.get());
  // The phone streams its face at 60 fps, jammed to house timecode, with a stray datagram beside.
  std::atomic<bool> streaming{true};
  std::thread streamer([&] {
    asio::io_context io;
    asio::ip::udp::socket tx(io, asio::ip::udp::v4());
    const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), phone->livelink_port());
    uint32_t frame = static_cast<uint32_t>(studio->house().FrameAt(SystemClock::Get()->Now()).value_or(0) * 2);
    auto next = std::chrono::steady_clock::now();
    while (streaming) {
      const std::string bytes = EncodeLiveLinkPacket(testing::Packet(frame++));
      tx.send_to(asio::buffer(bytes), to);
      if (frame % 7 == 0) tx.send_to(asio::buffer(std::string("not a packet")), to);
      next += std::chrono::microseconds(16667);
      std::this_thread::sleep_until(next);
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const int64_t now_frame = static_cast<int64_t>(studio->house().FrameAt(SystemClock::Get()->Now()).value_or(0));
  app->set_files(testing::PhoneCsv(now_frame, now_frame + 150), std::string(50000, 'm'));
  auto done = testing::RecordServiceTake(studio.get(), 2.0, "phone");
  EXPECT_TRUE(done.ok()) << done.status();
  out.take = *done;
  for (int i = 0; i < 300; ++i) {
    auto m = ReadManifest(done->path);
    if (m.ok() && !m->phones.empty() && phones->Settled(done->id)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  out.manifest = ReadManifest(done->path).value();
  streaming = false;
  streamer.join();
  phones.reset();
  studio->Shutdown();
  out.sent_to_app = app->received().size();
  return out;
}

// Replays `rec`'s take into `root` and compares it with the original: its one take, the same id,
// complete, every data file and take.json the same. The replayed take's folder ("" on failure).
std::string ReplayToTheSameFiles(const Recorded& rec, const std::string& root) {
  ReplayOptions o;
  o.log_dir = rec.take.path;
  o.root = root;
  auto r = RunReplay(o);
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok() || r->takes.size() != 1) {
    ADD_FAILURE() << "the replay made " << (r.ok() ? r->takes.size() : 0) << " takes, not 1";
    return "";
  }
  EXPECT_EQ(r->takes[0].id, rec.take.id);
  EXPECT_EQ(r->takes[0].state, "complete");
  EXPECT_EQ(testing::ReplayDigest(r->takes[0].path).value(), testing::ReplayDigest(rec.take.path).value())
      << testing::ManifestDiff(rec.take.path, r->takes[0].path);
  return r->takes[0].path;
}

TEST(ReplayTest, ALiveLinkPhoneTakeReplaysToTheSameFilesAndRecord) {
  testing::TempDir original, replayed;
  FakeLiveLinkApp app;
  const Recorded rec = RecordPhoneTake(&app, FakeLiveLinkApp::Confirm::kAlways, original.path());
  ASSERT_EQ(rec.take.state, TakeState::kComplete) << rec.take.failure;
  ASSERT_EQ(rec.manifest.phones.size(), 1u);
  const PhoneRecord& live = rec.manifest.phones[0];
  ASSERT_EQ(live.state, "fetched") << live.detail;
  ASSERT_EQ(live.files.size(), 2u);
  ASSERT_TRUE(fs::exists(rec.take.path + "/devicelog/A/phone.mcap"));

  // The same face frames (A/face.mcap), the same phone files, the same record: byte for byte.
  const std::string path = ReplayToTheSameFiles(rec, replayed.path());
  ASSERT_FALSE(path.empty());
  const TakeManifest again = ReadManifest(path).value();
  ASSERT_EQ(again.phones.size(), 1u);
  EXPECT_EQ(again.phones[0].state, "fetched");
  EXPECT_EQ(again.phones[0].stop_timecode, "10:00:05:00.000");
  const StreamRecord* face = nullptr;
  for (const StreamRecord& s : again.streams) {
    if (s.name == "A/face") face = &s;
  }
  ASSERT_NE(face, nullptr);
  EXPECT_EQ(face->device_id, "A/phone");
  EXPECT_GE(face->count, 110);  // the packets came through the parser again
  // Nothing was sent to the phone: no /RecordStart, no /Transport.
  EXPECT_EQ(app.received().size(), rec.sent_to_app);
  auto report = VerifyBundle(path);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->ok) << (report->problems.empty() ? "" : report->problems[0]);
}

// A phone that never confirmed: its take is whole, its record says why, and the replay's
// commands wait out the same tries on virtual time to the same record.
TEST(ReplayTest, APhoneThatNeverConfirmedReplaysToTheSameFailure) {
  testing::TempDir original, replayed;
  FakeLiveLinkApp app;
  const Recorded rec = RecordPhoneTake(&app, FakeLiveLinkApp::Confirm::kNever, original.path());
  ASSERT_EQ(rec.take.state, TakeState::kComplete) << rec.take.failure;
  ASSERT_EQ(rec.manifest.phones.size(), 1u);
  ASSERT_EQ(rec.manifest.phones[0].state, "failed");

  const std::string path = ReplayToTheSameFiles(rec, replayed.path());
  ASSERT_FALSE(path.empty());
  EXPECT_EQ(ReadManifest(path)->phones[0].detail, rec.manifest.phones[0].detail);
}

TEST(OriginalPhoneFilesTest, AFileOutsideTheBundleOrChangedSinceIsRefused) {
  testing::TempDir dir;
  fs::create_directories(dir.path() + "/A/phone");
  {
    std::ofstream(dir.path() + "/A/phone/x.csv") << "abc";
  }
  OriginalPhoneFiles files(dir.path());
  PhoneFileRecord f;
  f.file = "A/phone/x.csv";
  f.sha256 = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";  // SHA-256("abc")
  auto ok = files.Copy(f, dir.path() + "/copy.csv");
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(*ok, 3);
  f.sha256 = std::string(64, '0');
  EXPECT_EQ(files.Copy(f, dir.path() + "/copy2.csv").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_FALSE(fs::exists(dir.path() + "/copy2.csv"));
  for (const char* bad : {"../x.csv", "/etc/hostname", "A/../../x.csv", ""}) {
    f.file = bad;
    EXPECT_EQ(files.Copy(f, dir.path() + "/copy3.csv").status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  // A symlink in the bundle is not followed.
  fs::create_symlink("/etc/hostname", dir.path() + "/A/phone/link.csv");
  f.file = "A/phone/link.csv";
  EXPECT_FALSE(files.Copy(f, dir.path() + "/copy4.csv").ok());
  EXPECT_EQ(TakeFolderOfLog(dir.path()), "");
  EXPECT_EQ(files.Original("x", "A").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace duet
