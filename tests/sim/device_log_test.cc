// Device logs on the simulated studio: every seam's records land in devicelog/<device>.mcap with
// their pre-roll, and what the take's own files hold is explained by them (each recorded mocap
// frame is a logged datagram's arrival, each recorded picture a logged frame's bytes).

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/mocap.h"
#include "foxglove/CompressedImage.pb.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace dl = devicelog::v1;

struct Logged {
  std::string path;
  mcap::ScanResult scan;
  std::unique_ptr<MappedFile> map;  // the scan's messages point into it
  std::map<std::string, uint16_t> channels;  // topic -> id
};

std::unique_ptr<Logged> OpenLog(const std::string& path) {
  auto out = std::make_unique<Logged>();
  out->path = path;
  auto map = MappedFile::Open(path);
  if (!map.ok()) return nullptr;
  out->map = std::make_unique<MappedFile>(std::move(*map));
  auto scan = mcap::Scan(out->map->view());
  if (!scan.ok()) return nullptr;
  out->scan = std::move(*scan);
  for (const auto& [id, ch] : out->scan.channels) out->channels[ch.topic] = id;
  return out;
}

const DeviceLogRecord* FindLog(const TakeManifest& m, const std::string& device) {
  for (const DeviceLogRecord& d : m.device_logs) {
    if (d.device_id == device) return &d;
  }
  return nullptr;
}

TEST(DeviceLogTest, ASimTakeLogsEverySeamWithItsPreroll) {
  testing::TempDir dir;
  StudioConfig config = testing::SmallStudioConfig(dir.path());
  config.options.device_log.always = true;
  config.options.device_log.preroll_s = 2.0;
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 3.0);
  ASSERT_NE(studio, nullptr);
  ASSERT_TRUE(studio->Arm({.slate = "logged"}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok()) << take.status();
  const MonoNs start_ns = static_cast<MonoNs>(*studio->house().MonoOfFrame(static_cast<double>(*take->start_frame)));
  ASSERT_TRUE(studio->StopTake({.after_seconds = 2.0}).ok());
  auto done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  const TakeManifest m = ReadManifest(done.path).value();
  const MonoNs stop_ns = static_cast<MonoNs>(*studio->house().MonoOfFrame(static_cast<double>(m.stop_frame)));
  studio->Shutdown();

  std::set<std::string> devices;
  for (const DeviceLogRecord& d : m.device_logs) devices.insert(d.device_id);
  // The sim's rigs run through the real backends: each actor's V4L2 rig, ALSA microphones and
  // the face tracker are devices of their own.
  EXPECT_EQ(devices, (std::set<std::string>{"house-tc", "A/rig", "A/mics", "A/face", "B/rig", "B/mics", "B/face", "mocap"}));
  for (const DeviceLogRecord& d : m.device_logs) {
    SCOPED_TRACE(d.device_id);
    EXPECT_EQ(d.file, "devicelog/" + d.device_id + ".mcap");
    EXPECT_EQ(d.compression, "zstd");
    EXPECT_TRUE(d.dropped.empty());
    EXPECT_EQ(Sha256File(done.path + "/" + d.file).value(), d.sha256);
    auto log = OpenLog(done.path + "/" + d.file);
    ASSERT_NE(log, nullptr);
    EXPECT_TRUE(log->scan.has_footer);
    EXPECT_EQ(log->scan.profile, "duet-devicelog");
    EXPECT_EQ(static_cast<int64_t>(log->scan.messages.size()), d.messages);
    // The pre-roll: records from well before the start (2 s kept, 0.3 s lead), on to the stop.
    EXPECT_LT(d.first_ns, start_ns - 1'500 * kNsPerMs);
    EXPECT_GT(d.last_ns, stop_ns);
    // Per seam, sequence numbers count on without a hole.
    std::map<uint16_t, int64_t> last;
    for (const mcap::Message& msg : log->scan.messages) {
      auto [it, fresh] = last.try_emplace(msg.channel_id, msg.sequence);
      if (!fresh) EXPECT_EQ(msg.sequence, it->second + 1) << "channel " << msg.channel_id;
      it->second = msg.sequence;
    }
  }

  // Mocap: every recorded frame is one logged datagram's arrival, and the datagrams parse.
  auto mocap_log = OpenLog(done.path + "/devicelog/mocap.mcap");
  ASSERT_NE(mocap_log, nullptr);
  ASSERT_TRUE(mocap_log->channels.count("/udp"));
  std::set<uint64_t> arrivals;
  std::map<uint64_t, uint32_t> frame_at;
  for (const mcap::Message& msg : mocap_log->scan.messages) {
    dl::Datagram d;
    ASSERT_TRUE(d.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
    EXPECT_FALSE(d.source().empty());
    auto parsed = ParseViconObjectStream(d.payload());
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    arrivals.insert(msg.log_time);
    frame_at[msg.log_time] = parsed->frame_number;
  }
  auto recorded = OpenLog(done.path + "/mocap.mcap");
  ASSERT_NE(recorded, nullptr);
  ASSERT_GT(recorded->scan.messages.size(), 200u);
  for (const mcap::Message& msg : recorded->scan.messages) {
    ASSERT_TRUE(arrivals.count(msg.publish_time)) << "a recorded mocap frame no datagram explains";
  }

  // A's color: every recorded picture is the bytes of a V4L2 buffer the rig dequeued from the
  // simulated camera, with its timestamp; depth likewise on its own node.
  auto rig_log = OpenLog(done.path + "/devicelog/A/rig.mcap");
  ASSERT_NE(rig_log, nullptr);
  ASSERT_TRUE(rig_log->channels.count("/color"));
  ASSERT_TRUE(rig_log->channels.count("/depth"));
  std::map<int64_t, std::string> color_by_time;
  int64_t depth_buffers = 0;
  for (const mcap::Message& msg : rig_log->scan.messages) {
    if (msg.channel_id != rig_log->channels["/color"] && msg.channel_id != rig_log->channels["/depth"]) continue;
    dl::V4l2Buffer b;
    ASSERT_TRUE(b.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
    EXPECT_EQ(b.payload().size(), b.bytesused());
    if (msg.channel_id == rig_log->channels["/depth"]) {
      EXPECT_EQ(b.node(), "/dev/sim-A-depth");
      EXPECT_EQ(b.pixelformat(), "Z16");
      EXPECT_EQ(b.bytesused(), b.width() * b.height() * 2);
      ++depth_buffers;
      continue;
    }
    EXPECT_EQ(b.node(), "/dev/sim-A-color");
    EXPECT_EQ(b.pixelformat(), "MJPG");
    color_by_time[b.timestamp_ns()] = b.payload();
  }
  EXPECT_GT(depth_buffers, 60);
  // A's microphones: PCM reads through the ALSA capture path, S24_3LE, two channels.
  auto mics_log = OpenLog(done.path + "/devicelog/A/mics.mcap");
  ASSERT_NE(mics_log, nullptr);
  ASSERT_TRUE(mics_log->channels.count("/pcm"));
  int64_t pcm_reads = 0;
  for (const mcap::Message& msg : mics_log->scan.messages) {
    dl::PcmRead r;
    ASSERT_TRUE(r.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
    EXPECT_EQ(r.format(), "S24_3LE");
    EXPECT_EQ(r.channels(), 2u);
    EXPECT_EQ(r.payload().size(), static_cast<size_t>(r.frames()) * 2 * 3) << "whole 24-bit frames";
    EXPECT_NE(r.htimestamp_ns(), 0);
    ++pcm_reads;
  }
  EXPECT_GT(pcm_reads, 300);
  const StreamRecord* color = nullptr;
  for (const StreamRecord& s : m.streams) {
    if (s.name == "A/color") color = &s;
  }
  ASSERT_NE(color, nullptr);
  auto color_file = OpenLog(done.path + "/" + color->file);
  ASSERT_NE(color_file, nullptr);
  ASSERT_EQ(static_cast<int64_t>(color_file->scan.messages.size()), color->count);
  for (const mcap::Message& msg : color_file->scan.messages) {
    foxglove::CompressedImage img;
    ASSERT_TRUE(img.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())));
    auto it = color_by_time.find(static_cast<int64_t>(msg.publish_time));
    ASSERT_NE(it, color_by_time.end()) << "a recorded picture no logged frame explains";
    EXPECT_EQ(it->second, img.data());
  }

  // Verify checks the logs too: a flipped byte in one is found.
  auto report = VerifyBundle(done.path).value();
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
  {
    auto f = WritableFile::OpenExisting(done.path + "/devicelog/house-tc.mcap").value();
    ASSERT_TRUE(f->WriteAt(100, "\x5a", 1).ok());
  }
  report = VerifyBundle(done.path).value();
  EXPECT_FALSE(report.ok);
}

TEST(DeviceLogTest, ArmDeviceLogLogsThatTakeOnly) {
  testing::TempDir dir;
  StudioConfig config = testing::SmallStudioConfig(dir.path());
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 1.0);
  ASSERT_NE(studio, nullptr);
  EXPECT_FALSE(studio->device_log()->logging());
  ASSERT_TRUE(studio->Arm({.slate = "one", .device_log = true}).ok());
  EXPECT_TRUE(studio->device_log()->logging());
  auto one = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(one.ok());
  ASSERT_TRUE(studio->StopTake({.after_seconds = 1.0}).ok());
  auto done = studio->WaitForTake(one->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  EXPECT_FALSE(studio->device_log()->logging());
  const TakeManifest m1 = ReadManifest(done.path).value();
  EXPECT_EQ(m1.device_logs.size(), 8u);  // house, mocap, and each actor's rig, mics and face
  EXPECT_TRUE(VerifyBundle(done.path).value().ok);

  // Armed and aborted with the flag: logging stops again.
  ASSERT_TRUE(studio->Arm({.slate = "gone", .device_log = true}).ok());
  EXPECT_TRUE(studio->device_log()->logging());
  ASSERT_TRUE(studio->AbortTake().ok());
  EXPECT_FALSE(studio->device_log()->logging());

  ASSERT_TRUE(studio->Arm({.slate = "two"}).ok());
  auto two = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(two.ok());
  ASSERT_TRUE(studio->StopTake({.after_seconds = 1.0}).ok());
  auto done2 = studio->WaitForTake(two->id, 30000).value();
  ASSERT_EQ(done2.state, TakeState::kComplete) << done2.failure;
  EXPECT_TRUE(ReadManifest(done2.path).value().device_logs.empty());
  EXPECT_FALSE(std::filesystem::exists(done2.path + "/devicelog"));
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
