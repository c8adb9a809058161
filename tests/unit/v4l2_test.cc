// The V4L2 backend above the syscall seam, on a fake UVC camera (tests/support/fake_v4l2.h).

#include <gtest/gtest.h>
#include <turbojpeg.h>

#include <chrono>
#include <mutex>
#include <thread>

#include "duet/time/frame_index.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/v4l2.h"
#include "tests/support/fake_v4l2.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using testing::FakeV4l2;
using v4l2::FourCc;
using v4l2::Mode;

constexpr Rational k30{30, 1};

// A RealSense-like rig: depth on interface 0 (with its metadata node), color on interface 3.
void AddRig(FakeV4l2* cam, const std::string& usb, const std::string& serial, int first_node) {
  auto name = [&](int i) { return "video" + std::to_string(first_node + i); };
  cam->AddUsbDevice(usb, "8086", "0b07", serial,
                    {{name(0), usb + ":1.0", false, {{FourCc("Z16 "), 640, 480, k30}, {FourCc("Z16 "), 1280, 720, k30}}},
                     {name(1), usb + ":1.0", true, {}},
                     {name(2), usb + ":1.3", false,
                      {{FourCc("MJPG"), 640, 480, k30}, {FourCc("MJPG"), 1280, 720, k30}, {FourCc("YUYV"), 640, 480, k30},
                       {FourCc("NV12"), 640, 480, k30}}}});
}

// Collects what a device pushes.
class Collector final : public StreamOutput {
 public:
  void PushImage(std::shared_ptr<const ImageFrame> f) override {
    std::lock_guard<std::mutex> lock(mu);
    frames.push_back(std::move(f));
  }
  void PushMocap(std::shared_ptr<const MocapObjectsFrame>) override {}
  void PushFace(std::shared_ptr<const FaceFrame>) override {}
  void PushAudio(std::shared_ptr<const CapturedAudio>) override {}
  void ReportFault(const std::string& detail, bool lost) override {
    std::lock_guard<std::mutex> lock(mu);
    faults.emplace_back(detail, lost);
  }
  size_t count() {
    std::lock_guard<std::mutex> lock(mu);
    return frames.size();
  }
  bool WaitFor(size_t n, int ms) {
    for (int i = 0; i < ms / 10; ++i) {
      if (count() >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return count() >= n;
  }
  std::mutex mu;
  std::vector<std::shared_ptr<const ImageFrame>> frames;
  std::vector<std::pair<std::string, bool>> faults;
};

v4l2::RigConfig Rig(const FakeV4l2& cam, const std::string& device) {
  v4l2::RigConfig r;
  r.actor = "A";
  r.device = device;
  r.color = {true, FourCc("MJPG"), 640, 480, k30};
  r.depth = {true, FourCc("Z16 "), 640, 480, k30};
  r.sysfs_root = cam.sysfs_root();
  r.dev_root = cam.dev_root();
  return r;
}

TEST(V4l2NodesTest, ARigIsFoundByItsSerialOrUsbPathNeverByIndex) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  AddRig(&cam, "3-1.4", "RS-B", 3);
  const auto all = v4l2::ListNodes(cam.sysfs_root(), cam.dev_root());
  ASSERT_EQ(all.size(), 6u);
  EXPECT_EQ(all[0].interface, "1-2:1.0");
  EXPECT_EQ(all[0].vid, "8086");
  EXPECT_EQ(all[3].usb_path, "3-1.4");
  auto b = v4l2::NodesOf(all, "RS-B");
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(b->size(), 3u);
  EXPECT_EQ((*b)[0].dev_path, cam.dev_root() + "/video3");
  auto by_path = v4l2::NodesOf(all, "1-2");
  ASSERT_TRUE(by_path.ok());
  EXPECT_EQ((*by_path)[2].serial, "RS-A");
  auto by_sysfs = v4l2::NodesOf(all, (*by_path)[0].sysfs_device);
  ASSERT_TRUE(by_sysfs.ok());
  EXPECT_EQ(by_sysfs->size(), 3u);
  auto none = v4l2::NodesOf(all, "RS-C");
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("1-2 serial RS-A"), std::string::npos) << none.status();
  EXPECT_NE(none.status().message().find("3-1.4 serial RS-B"), std::string::npos);
}

TEST(V4l2NodeTest, NegotiatesAModeAndRefusesOneItCannotDoWithTheList) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  auto node = v4l2::Node::Open(&cam, cam.dev_root() + "/video2");
  ASSERT_TRUE(node.ok()) << node.status();
  EXPECT_TRUE((*node)->video_capture());
  EXPECT_FALSE((*node)->meta_capture());
  auto modes = (*node)->Modes();
  ASSERT_TRUE(modes.ok());
  EXPECT_EQ(modes->size(), 4u);
  EXPECT_TRUE((*node)->SetMode({FourCc("MJPG"), 1280, 720, k30}).ok());
  const absl::Status refused = (*node)->SetMode({FourCc("MJPG"), 1920, 1080, k30});
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("cannot do MJPG 1920x1080@30"), std::string::npos) << refused;
  EXPECT_NE(refused.message().find("MJPG 1280x720@30, YUYV 640x480@30"), std::string::npos) << refused;
  EXPECT_FALSE((*node)->SetMode({FourCc("MJPG"), 640, 480, Rational{60, 1}}).ok());
  auto meta = v4l2::Node::Open(&cam, cam.dev_root() + "/video1");
  ASSERT_TRUE(meta.ok());
  EXPECT_TRUE((*meta)->meta_capture());
  EXPECT_EQ((*meta)->MetaFormat().value(), FourCc("UVCH"));
  EXPECT_EQ(v4l2::Node::Open(&cam, cam.dev_root() + "/video9").status().code(), absl::StatusCode::kUnavailable);
}

TEST(V4l2NodeTest, StreamsThroughMmapBuffersAndClosesEverything) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  {
    auto node = v4l2::Node::Open(&cam, cam.dev_root() + "/video0");
    ASSERT_TRUE(node.ok());
    ASSERT_TRUE((*node)->SetMode({FourCc("Z16 "), 640, 480, k30}).ok());
    ASSERT_TRUE((*node)->StartStreaming(4).ok());
    EXPECT_EQ((*node)->buffers(), 4);
    uint32_t last = 0;
    for (int i = 0; i < 5; ++i) {
      auto b = (*node)->Dequeue(500);
      ASSERT_TRUE(b.ok()) << b.status();
      EXPECT_EQ(b->data.size(), 640u * 480 * 2);
      EXPECT_TRUE(b->monotonic());
      EXPECT_FALSE(b->error());
      EXPECT_EQ(FakeV4l2::MarkerOf(b->data), b->sequence);
      if (i > 0) {
        EXPECT_EQ(b->sequence, last + 1);
      }
      last = b->sequence;
      ASSERT_TRUE((*node)->Requeue(*b).ok());
    }
    EXPECT_EQ((*node)->Dequeue(0).status().code(), absl::StatusCode::kDeadlineExceeded);
  }
  EXPECT_EQ(cam.open_fds(), 0);
}

// Blocks as uvcvideo lays them out: {u64 ts, u16 sof, u8 length, u8 flags, PTS, SCR, vendor}.
std::vector<uint8_t> MetaBlock(uint64_t ts, uint16_t sof, uint8_t flags, uint32_t pts, uint32_t stc, uint16_t scr_sof,
                               const std::vector<uint8_t>& vendor = {}) {
  std::vector<uint8_t> b(10);
  std::memcpy(b.data(), &ts, 8);
  std::memcpy(b.data() + 8, &sof, 2);
  std::vector<uint8_t> h = {0, flags};
  auto le32 = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) h.push_back(static_cast<uint8_t>(v >> (8 * i)));
  };
  if (flags & 4) le32(pts);
  if (flags & 8) {
    le32(stc);
    h.push_back(static_cast<uint8_t>(scr_sof & 0xFF));
    h.push_back(static_cast<uint8_t>(scr_sof >> 8));
  }
  h.insert(h.end(), vendor.begin(), vendor.end());
  h[0] = static_cast<uint8_t>(h.size());
  b.insert(b.end(), h.begin(), h.end());
  return b;
}

TEST(V4l2UvcMetaTest, ParsesPayloadHeadersAndTheD4xxFrameCounter) {
  // Two headers for one frame: the last one's receive time, the first one's PTS kept.
  std::vector<uint8_t> buf = MetaBlock(1'000'000'123, 0x155, 0x04 | 0x08 | 0x02, 0xDEADBEEF, 0x01020304, 0xF9A);
  const std::vector<uint8_t> second = MetaBlock(1'000'400'000, 0x156, 0x08, 0, 0x05060708, 0x7FF);
  buf.insert(buf.end(), second.begin(), second.end());
  auto m = v4l2::ParseUvcMeta(buf);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->headers, 2);
  EXPECT_EQ(m->host_ns, 1'000'400'000);
  EXPECT_EQ(m->usb_sof, 0x156);
  EXPECT_TRUE(m->has_pts);
  EXPECT_EQ(m->pts, 0xDEADBEEFu);
  EXPECT_EQ(m->scr_stc, 0x05060708u);
  EXPECT_EQ(m->scr_sof, 0x7FF);
  EXPECT_FALSE(m->has_frame_counter);

  // D4XX: a Capture Timing block (id 0x80000001, 40 bytes) after the standard header.
  std::vector<uint8_t> timing(40, 0);
  auto put = [&](size_t at, uint32_t v) {
    for (int i = 0; i < 4; ++i) timing[at + static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (8 * i));
  };
  put(0, 0x80000001);
  put(4, 40);
  put(16, 4242);    // frame counter
  put(20, 987654);  // optical timestamp
  auto d4 = v4l2::ParseUvcMeta(MetaBlock(5, 1, 0x0C, 7, 8, 9, timing));
  ASSERT_TRUE(d4.ok()) << d4.status();
  EXPECT_TRUE(d4->has_frame_counter);
  EXPECT_EQ(d4->frame_counter, 4242u);
  EXPECT_EQ(d4->optical_us, 987654u);

  // Truncated and lying buffers are refused, never read past.
  std::vector<uint8_t> cut(buf.begin(), buf.begin() + 15);
  EXPECT_EQ(v4l2::ParseUvcMeta(cut).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<uint8_t> liar = MetaBlock(1, 1, 0x0C, 1, 2, 3);
  liar[10] = 200;  // a header length past the end
  EXPECT_FALSE(v4l2::ParseUvcMeta(liar).ok());
  std::vector<uint8_t> short_pts = MetaBlock(1, 1, 0, 0, 0, 0);
  short_pts[11] = 0x04;  // PTS flagged in a 2-byte header
  EXPECT_FALSE(v4l2::ParseUvcMeta(short_pts).ok());
  EXPECT_FALSE(v4l2::ParseUvcMeta({}).ok());
}

TEST(V4l2JpegTest, YuyvAndNv12BecomeJpegsOfTheirSize) {
  v4l2::JpegEncoder enc;
  const int w = 64, h = 48;
  std::vector<uint8_t> yuyv(static_cast<size_t>(w * h * 2), 128);
  std::vector<uint8_t> nv12(static_cast<size_t>(w * h * 3 / 2), 128);
  for (const auto& [fourcc, raw, samp] : {std::tuple{FourCc("YUYV"), &yuyv, TJSAMP_422}, std::tuple{FourCc("NV12"), &nv12, TJSAMP_420}}) {
    std::string jpeg;
    ASSERT_TRUE(enc.Encode(fourcc, w, h, *raw, 90, &jpeg).ok());
    tjhandle d = tjInitDecompress();
    int jw = 0, jh = 0, js = -1, jc = -1;
    ASSERT_EQ(tjDecompressHeader3(d, reinterpret_cast<const unsigned char*>(jpeg.data()), jpeg.size(), &jw, &jh, &js, &jc), 0);
    tjDestroy(d);
    EXPECT_EQ(jw, w);
    EXPECT_EQ(jh, h);
    EXPECT_EQ(js, samp);
  }
  std::string jpeg;
  EXPECT_EQ(enc.Encode(FourCc("YUYV"), w, h, std::span<const uint8_t>(yuyv.data(), 100), 90, &jpeg).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(V4l2RigTest, GapsErrorsAndShortBuffersAreCountedAndMetadataRidesAlong) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  FakeV4l2::Faults faults;
  faults.skip = {5, 6, 7};
  faults.error = {10};
  faults.short_buffer = {12};
  faults.slow_ms = {{14, 60}};
  cam.set_faults(faults);
  auto rig = v4l2::MakeRigDevice(Rig(cam, "RS-A"), &cam, SystemClock::Get());
  ASSERT_EQ(rig->info().streams.size(), 2u);
  EXPECT_EQ(rig->info().streams[1].name, "A/depth");
  EXPECT_EQ(rig->info().streams[1].format, "16UC1");
  Collector color, depth;
  StreamOutputs outs;
  outs.Bind("A/color", &color);
  outs.Bind("A/depth", &depth);
  ASSERT_TRUE(rig->Start(outs).ok());
  ASSERT_TRUE(depth.WaitFor(20, 3000));
  ASSERT_TRUE(color.WaitFor(20, 3000));
  rig->Stop();
  const auto stats = rig->node_stats();
  ASSERT_EQ(stats.size(), 2u);
  for (const v4l2::NodeStats& s : stats) {
    EXPECT_EQ(s.sequence_gaps, 3u) << s.path;
    EXPECT_EQ(s.error_buffers, 1u) << s.path;
    EXPECT_FALSE(s.non_monotonic);
  }
  EXPECT_EQ(stats[1].bad_size, 1u);  // depth: half a frame; a short MJPEG still starts with its SOI
  // Depth frames are the camera's bytes, counted on the driver's sequence.
  std::vector<uint64_t> seq;
  for (const auto& f : depth.frames) {
    EXPECT_EQ(f->data.size(), 640u * 480 * 2);
    EXPECT_EQ(FakeV4l2::MarkerOf(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(f->data.data()), f->data.size())),
              f->sequence);
    seq.push_back(f->sequence);
  }
  EXPECT_EQ(std::vector<uint64_t>(seq.begin(), seq.begin() + 12), (std::vector<uint64_t>{0, 1, 2, 3, 4, 8, 9, 11, 13, 14, 15, 16}));
  // The depth node has a UVC metadata node on its interface; color does not.
  ASSERT_TRUE(depth.frames[3]->hardware_clock.has_value());
  EXPECT_TRUE(depth.frames[3]->hardware_clock->has_pts);
  EXPECT_FALSE(color.frames[3]->hardware_clock.has_value());
  EXPECT_GT(stats[1].metadata, 15u);
  // MJPEG is stored as sent.
  EXPECT_EQ(static_cast<uint8_t>(color.frames[0]->data[0]), 0xFF);
  EXPECT_EQ(static_cast<uint8_t>(color.frames[0]->data[1]), 0xD8);
  // Stamps are the driver's (start of exposure), close to the truth.
  const auto truth = cam.delivered();
  for (const auto& f : depth.frames) {
    for (const auto& t : truth) {
      if (t.node == cam.dev_root() + "/video0" && t.sequence == f->sequence) {
        EXPECT_NEAR(f->timestamp_ns, t.exposure_ns, 300'000);
      }
    }
  }
}

TEST(V4l2RigTest, AModeTheCameraCannotDoFailsTheStartWithWhatItCan) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  v4l2::RigConfig config = Rig(cam, "RS-A");
  config.depth.width = 848;
  config.depth.height = 480;
  auto rig = v4l2::MakeRigDevice(config, &cam, SystemClock::Get());
  Collector color, depth;
  StreamOutputs outs;
  outs.Bind("A/color", &color);
  outs.Bind("A/depth", &depth);
  const absl::Status s = rig->Start(outs);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("cannot do Z16 848x480@30; it offers Z16 640x480@30, Z16 1280x720@30"), std::string::npos) << s;
  config.device = "RS-Z";
  auto absent = v4l2::MakeRigDevice(config, &cam, SystemClock::Get());
  EXPECT_EQ(absent->Start(outs).code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(cam.open_fds(), 0);
}

TEST(V4l2RigTest, UnpluggedMidStreamItReopensAndKeepsCountingByTime) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  v4l2::RigConfig config = Rig(cam, "RS-A");
  config.color = {true, FourCc("YUYV"), 640, 480, k30};  // JPEG-encoded on the worker
  auto rig = v4l2::MakeRigDevice(config, &cam, SystemClock::Get());
  Collector color, depth;
  StreamOutputs outs;
  outs.Bind("A/color", &color);
  outs.Bind("A/depth", &depth);
  ASSERT_TRUE(rig->Start(outs).ok());
  ASSERT_TRUE(depth.WaitFor(10, 3000));
  cam.Unplug("1-2");
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  const size_t during = depth.count();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(depth.count(), during);  // nothing while it is away
  cam.Replug("1-2");
  ASSERT_TRUE(depth.WaitFor(during + 15, 5000));
  ASSERT_TRUE(color.WaitFor(25, 5000));
  rig->Stop();
  {
    std::lock_guard<std::mutex> lock(depth.mu);
    bool lost = false, back = false;
    for (const auto& [detail, is_lost] : depth.faults) {
      if (is_lost) lost = true;
      if (lost && !is_lost) back = true;
    }
    EXPECT_TRUE(lost);
    EXPECT_TRUE(back);
    // The driver hands over the node's own counts and marks the first frame after the re-open,
    // which counts from 0 again; the core's indexer carries the counter on by time, so the
    // jump is the frames the camera was away for.
    int restarts = 0;
    FrameIndexer indexer(63, 1e9 / 30, TimestampKind::kStamped);
    std::vector<IndexedFrame> indexed;
    for (const auto& f : depth.frames) {
      if (f->counter_restarted) {
        ++restarts;
        EXPECT_LT(f->sequence, 5u) << "a re-opened node counts from 0";
      }
      for (IndexedFrame& i : indexer.Add(f, std::nullopt)) indexed.push_back(std::move(i));
    }
    EXPECT_EQ(restarts, 1);
    ASSERT_EQ(indexed.size(), depth.frames.size());
    uint64_t jump = 0;
    for (size_t i = 1; i < indexed.size(); ++i) {
      EXPECT_GT(indexed[i].counter, indexed[i - 1].counter);
      const double dt = static_cast<double>(indexed[i].frame->timestamp_ns - indexed[i - 1].frame->timestamp_ns) / 1e9;
      const uint64_t dn = indexed[i].counter - indexed[i - 1].counter;
      if (dn > 1) {
        jump = dn;
        EXPECT_NEAR(static_cast<double>(dn), dt * 30, 1.0);
        EXPECT_EQ(indexed[i].index - indexed[i - 1].index, static_cast<int64_t>(dn)) << "the index steps as the counter";
      }
    }
    EXPECT_GT(jump, 25u);
    EXPECT_EQ(indexer.stats().jumps, 0) << "a marked restart is no unexplained jump";
    EXPECT_EQ(indexer.stats().restarts, 1) << "it is carried on by time, its index decided by the stamps' votes";
  }
  EXPECT_GE(rig->node_stats()[1].reopens, 1u);
  // YUYV came out as JPEG.
  EXPECT_EQ(static_cast<uint8_t>(color.frames.back()->data[0]), 0xFF);
  EXPECT_EQ(rig->node_stats()[0].encoder_drops, 0u);
  EXPECT_EQ(cam.open_fds(), 0);
}

TEST(V4l2RigTest, TimestampsOnAnotherClockAreReplacedAndFlagged) {
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  AddRig(&cam, "1-2", "RS-A", 0);
  cam.set_monotonic_flag(false);
  v4l2::RigConfig config = Rig(cam, "RS-A");
  config.color.enabled = false;
  auto rig = v4l2::MakeRigDevice(config, &cam, SystemClock::Get());
  ASSERT_EQ(rig->info().streams.size(), 1u);
  Collector depth;
  StreamOutputs outs;
  outs.Bind("A/depth", &depth);
  ASSERT_TRUE(rig->Start(outs).ok());
  ASSERT_TRUE(depth.WaitFor(3, 3000));
  rig->Stop();
  EXPECT_TRUE(rig->node_stats()[0].non_monotonic);
}

TEST(V4l2BackendTest, TheVideoBlockIsCheckedKeyByKey) {
  BackendRegistry registry;
  testing::TempDir dir;
  FakeV4l2 cam(dir.path());
  RegisterV4l2Backend(&registry, &cam, cam.sysfs_root(), cam.dev_root());
  auto check = [&](const nlohmann::json& b) {
    return registry.Validate(BackendRole::kRig, "v4l2", b, "actors[0].video", {"backend"});
  };
  EXPECT_TRUE(check({{"device", "RS-A"}, {"color_format", "YUYV"}, {"depth_format", "Y16"}}).ok());
  EXPECT_NE(check(nlohmann::json::object()).message().find("actors[0].video.device"), std::string::npos);
  EXPECT_NE(check({{"device", "RS-A"}, {"color_format", "H264"}}).message().find("actors[0].video.color_format"), std::string::npos);
  EXPECT_NE(check({{"device", "RS-A"}, {"depth_format", 16}}).message().find("actors[0].video.depth_format"), std::string::npos);
  EXPECT_NE(check({{"device", "RS-A"}, {"buffers", 1}}).message().find("actors[0].video.buffers"), std::string::npos);
  EXPECT_NE(check({{"device", "RS-A"}, {"fps", 30}}).message().find("actors[0].video.fps"), std::string::npos);
  EXPECT_FALSE(check({{"device", "RS-A"}, {"color_format", "none"}, {"depth_format", "none"}}).ok());
}

}  // namespace
}  // namespace duet

#include "duet/drivers/usb.h"

namespace duet {
namespace {

TEST(UsbRigTest, ARigIsItsVidPidAndSerialAndHotplugIsIdempotent) {
  auto rig = ParseRigUsb("8086:0b07:123456789012");
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->vid, 0x8086);
  EXPECT_EQ(rig->pid, 0x0b07);
  EXPECT_EQ(rig->ToString(), "8086:0b07:123456789012");
  for (const char* bad : {"8086:0b07", "808:0b07:x", "zzzz:0b07:x", "8086:0b07:"}) EXPECT_FALSE(ParseRigUsb(bad).ok()) << bad;
  std::vector<std::string> changes;
  RigPresence p(*rig, [&](bool present, const std::string& path) { changes.push_back((present ? "+" : "-") + path); });
  const UsbDeviceId other{0x8086, 0x0b07, "999", "1-3"};
  const UsbDeviceId mine{0x8086, 0x0b07, "123456789012", "1-2"};
  p.OnEvent(false, {0x8086, 0x0b07, "", "1-2"});  // a departure without an arrival
  p.OnEvent(true, other);                          // another camera of the same model
  p.OnEvent(true, mine);
  p.OnEvent(true, mine);                           // reported twice (ENUMERATE and the event)
  EXPECT_TRUE(p.present());
  p.OnEvent(false, {0x8086, 0x0b07, "", "1-3"});  // the other one leaves
  EXPECT_TRUE(p.present());
  p.OnEvent(false, {0x8086, 0x0b07, "", "1-2"});
  p.OnEvent(true, {0x8086, 0x0b07, "123456789012", "2-1.4"});  // back on another port
  EXPECT_EQ(changes, (std::vector<std::string>{"+1-2", "-1-2", "+2-1.4"}));
  EXPECT_EQ(p.arrivals(), 2u);
  EXPECT_EQ(p.departures(), 1u);
}

}  // namespace
}  // namespace duet
