// How devices are wired into the core: streams bound by name, one frame type per stream kind,
// and a studio composed only through the backend registry.

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "daemon/backends.h"
#include "daemon/config.h"
#include "daemon/core/capture.h"
#include "daemon/core/studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

StreamDescriptor Descriptor(const std::string& name, StreamKind kind) {
  StreamDescriptor d;
  d.name = name;
  d.kind = kind;
  d.actor = "A";
  d.device_id = "A/test";
  d.rate = kind == StreamKind::kAudio ? Rational{48000, 1} : Rational{30, 1};
  d.timestamps = TimestampKind::kStamped;
  return d;
}

TEST(StreamOutputsTest, BindsByNameAndNamesWhatIsMissing) {
  SystemClock clock;
  CaptureStream color(Descriptor("A/color", StreamKind::kColor), 2, 10, &clock, nullptr);
  StreamOutputs outputs;
  outputs.Bind("A/color", &color);
  auto found = outputs.For("A/color");
  ASSERT_TRUE(found.ok());
  EXPECT_EQ(*found, &color);
  auto missing = outputs.For("A/mic/main");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("A/mic/main"), std::string::npos);
}

TEST(CaptureStreamTest, EachStreamTakesOnlyItsKindsFrames) {
  SystemClock clock;
  CaptureStream color(Descriptor("A/color", StreamKind::kColor), 2, 10, &clock, nullptr);
  CaptureStream depth(Descriptor("A/depth", StreamKind::kDepth), 2, 10, &clock, nullptr);
  CaptureStream face(Descriptor("A/face", StreamKind::kFace), 2, 10, &clock, nullptr);
  CaptureStream mocap(Descriptor("mocap", StreamKind::kMocap), 2, 10, &clock, nullptr);
  CaptureStream audio(Descriptor("A/audio", StreamKind::kAudio), 2, 10, &clock, nullptr);
  const MonoNs t0 = clock.Now();
  for (int i = 0; i < 3; ++i) {
    auto image = std::make_shared<ImageFrame>();
    image->sequence = static_cast<uint64_t>(i);
    image->timestamp_ns = t0 + i * 33'333'333;
    image->data = "jpeg";
    color.PushImage(image);
    depth.PushImage(image);
    // Wrong kinds: an image into face and mocap, face weights into color, mocap into audio.
    face.PushImage(image);
    mocap.PushImage(image);
    auto weights = std::make_shared<FaceFrame>();
    weights->sequence = static_cast<uint64_t>(i);
    weights->timestamp_ns = image->timestamp_ns;
    color.PushFace(weights);
    face.PushFace(weights);
    auto objects = std::make_shared<MocapObjectsFrame>();
    objects->sequence = static_cast<uint64_t>(i);
    objects->timestamp_ns = image->timestamp_ns;
    objects->objects.resize(2);
    mocap.PushMocap(objects);
    auto period = std::make_shared<CapturedAudio>();
    period->channels = 2;
    period->SetInt32Samples(std::vector<int32_t>(960, 0));
    period->first_sample = i * 480;
    period->timestamp_ns = t0 + i * 10'000'000;
    audio.PushAudio(period);
    color.PushAudio(period);
  }
  EXPECT_EQ(color.stats().received, 3u);
  EXPECT_EQ(color.stats().wrong_kind, 6u);
  EXPECT_EQ(depth.stats().received, 3u);
  EXPECT_EQ(depth.stats().wrong_kind, 0u);
  EXPECT_EQ(face.stats().received, 3u);
  EXPECT_EQ(face.stats().wrong_kind, 3u);
  EXPECT_EQ(mocap.stats().received, 3u);
  EXPECT_EQ(mocap.stats().wrong_kind, 3u);
  EXPECT_EQ(audio.stats().received, 3u);
  // What a ring holds is of its stream's type.
  uint64_t cursor = color.frames().oldest_seq();
  uint64_t missed = 0;
  auto rung = color.frames().ReadFrom(&cursor, &missed);
  ASSERT_EQ(rung.size(), 3u);
  for (const auto& f : rung) EXPECT_NE(dynamic_cast<const ImageFrame*>(f->frame.get()), nullptr);
  cursor = mocap.frames().oldest_seq();
  auto objects = mocap.frames().ReadFrom(&cursor, &missed);
  ASSERT_EQ(objects.size(), 3u);
  EXPECT_EQ(dynamic_cast<const MocapObjectsFrame&>(*objects[0]->frame).objects.size(), 2u);
}

// A device that declares streams and records which outputs it was handed.
class DeclaredDevice final : public Device {
 public:
  DeclaredDevice(std::string id, std::vector<std::string> streams) {
    info_.id = std::move(id);
    info_.kind = "test";
    for (const std::string& s : streams) info_.streams.push_back(Descriptor(s, StreamKind::kColor));
  }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(const StreamOutputs& outputs) override {
    for (const StreamDescriptor& d : info_.streams) {
      auto o = outputs.For(d.name);
      if (!o.ok()) return o.status();
      bound_.insert(d.name);
    }
    return absl::OkStatus();
  }
  void Stop() override {}
  const std::set<std::string>& bound() const { return bound_; }

 private:
  DeviceInfo info_;
  std::set<std::string> bound_;
};

// A held audio line stays through a step of the stamps (the samples ran on); released, the
// confirmed jump applies.
TEST(CaptureStreamTest, AHeldAudioLineStaysThroughAStepOfItsStamps) {
  SystemClock clock;
  CaptureStream audio(Descriptor("A/audio", StreamKind::kAudio), 2, 10, &clock, nullptr);
  const int64_t period = 480;                      // 10 ms at 48 kHz
  const int64_t period_ns = 10'000'000;
  int64_t sample = 0;
  auto push = [&](int n, int64_t step_ns) {
    for (int i = 0; i < n; ++i, sample += period) {
      auto a = std::make_shared<CapturedAudio>();
      a->first_sample = sample;
      a->timestamp_ns = 1'000'000'000 + sample / period * period_ns + step_ns;
      a->channels = 1;
      a->SetInt32Samples(std::vector<int32_t>(static_cast<size_t>(period), 0));
      audio.PushAudio(a);
    }
  };
  push(100, 0);
  ASSERT_TRUE(audio.fit().has_value());
  const double before = audio.fit()->Map(static_cast<double>(sample));
  audio.HoldLine(true);
  push(50, 50'000'000);  // the stamps 50 ms late from here on
  EXPECT_NEAR(audio.fit()->Map(static_cast<double>(sample)), before + 50 * period_ns, 1e5);
  EXPECT_EQ(audio.stats().timeline.discontinuities, 0);
  audio.HoldLine(false);
  EXPECT_EQ(audio.stats().timeline.discontinuities, 1);
  EXPECT_NEAR(audio.fit()->Map(static_cast<double>(sample)), before + 50 * period_ns + 50'000'000, 1e6);
}

// A driver hands over its PCM's own count and marks the first period after a re-open (which
// counts from 0); the stream places it on its count by time, so what its consumers read runs on
// across the restart with the time away as a gap, and the period's LTC line moves with it.
TEST(CaptureStreamTest, ARestartedAudioCounterIsPlacedOnTheStreamsCountByTime) {
  SystemClock clock;
  CaptureStream audio(Descriptor("A/audio", StreamKind::kAudio), 2, 10, &clock, nullptr);
  const int64_t period = 480;  // 10 ms at 48 kHz
  auto push = [&](int64_t first, MonoNs ts, bool restarted) {
    auto a = std::make_shared<CapturedAudio>();
    a->first_sample = first;
    a->counter_restarted = restarted;
    a->timestamp_ns = ts;
    a->channels = 1;
    a->SetInt32Samples(std::vector<int32_t>(static_cast<size_t>(period), 0));
    a->timecode_line = AudioTimecodeLine{1000, static_cast<double>(first) + 12.5, 1600};
    audio.PushAudio(a);
  };
  for (int i = 0; i < 50; ++i) push(i * period, 1'000'000'000 + i * 10'000'000, false);
  // Away for 0.3 s (30 periods), then a new PCM from 0, and on; its first 32 periods are held
  // while its place is decided (duet/time/sample_index.h), then handed on.
  const int after = static_cast<int>(SampleIndexer::kAfterPeriods);
  for (int i = 0; i < after - 1; ++i) push(i * period, 1'000'000'000 + (80 + i) * 10'000'000, i == 0);
  uint64_t cursor = 0, missed = 0;
  EXPECT_EQ(audio.audio().ReadFrom(&cursor, &missed).size(), 50u) << "held";
  push((after - 1) * period, 1'000'000'000 + (80 + after - 1) * 10'000'000, false);
  cursor = 0;
  const auto read = audio.audio().ReadFrom(&cursor, &missed);
  ASSERT_EQ(read.size(), static_cast<size_t>(50 + after));
  EXPECT_EQ(read[49]->first_sample, 49 * period);
  EXPECT_EQ(read[50]->first_sample, 80 * period) << "placed where its time says, the 30 periods away a gap";
  for (int i = 50; i < 50 + after; ++i) {
    EXPECT_EQ(read[static_cast<size_t>(i)]->first_sample, (30 + i) * period);
    EXPECT_DOUBLE_EQ(read[static_cast<size_t>(i)]->timecode_line->sample, static_cast<double>((30 + i) * period) + 12.5);
  }
  // The stream's line runs on through the restart: the fit knows no discontinuity.
  EXPECT_EQ(audio.stats().timeline.discontinuities, 0);
}

TEST(StudioWiringTest, AStreamNameGivenTwiceIsRefusedAtStart) {
  testing::TempDir dir;
  SystemClock clock;
  StudioOptions o;
  o.root = dir.path();
  o.house_rate = FrameRate::Parse("30").value();
  o.actors = {"A"};
  Studio studio(o, &clock);
  auto first = std::make_unique<DeclaredDevice>("A/rig", std::vector<std::string>{"A/color", "A/depth"});
  const DeclaredDevice* rig = first.get();
  studio.AddDevice(std::move(first));
  studio.AddDevice(std::make_unique<DeclaredDevice>("A/phone", std::vector<std::string>{"A/color"}));
  absl::Status s = studio.Start();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("A/color"), std::string::npos);
  EXPECT_NE(s.message().find("A/phone"), std::string::npos);
  EXPECT_TRUE(rig->bound().empty());
}

// A registry with the studio's backends plus a "bench" head rig, to show that BuildStudio
// builds whatever the config names, through the registry alone.
TEST(StudioWiringTest, BuildStudioAsksTheRegistryForEveryRole) {
  BackendRegistry registry = StudioBackends();
  std::vector<std::string> asked;
  Backend bench;
  bench.name = "bench";
  bench.role = BackendRole::kRig;
  bench.keys = {"serial"};
  bench.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    return MakeBackendConfig(in.block.value("serial", std::string()));
  };
  bench.make_devices = [&asked](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto serial = ConfigOf<std::string>(c);
    if (!serial.ok()) return serial.status();
    asked.push_back(c.actor + " " + **serial + (c.rig_carries_mics ? " with mics" : ""));
    std::vector<std::unique_ptr<Device>> out;
    out.push_back(std::make_unique<DeclaredDevice>(c.actor + "/rig", std::vector<std::string>{c.actor + "/color"}));
    return out;
  };
  ASSERT_TRUE(registry.Register(bench).ok());
  EXPECT_EQ(registry.Register(bench).code(), absl::StatusCode::kAlreadyExists);

  testing::TempDir dir;
  auto config = ParseStudioConfig(R"({"actors": [
      {"name": "A", "video": {"backend": "bench", "serial": "R1"}, "mics": {"backend": "alsa", "pcm": "null"}},
      {"name": "B"}]})", registry);
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = dir.path();
  SystemClock clock;
  auto studio = BuildStudio(*config, &clock, registry, nullptr);
  ASSERT_TRUE(studio.ok()) << studio.status();
  EXPECT_EQ(asked, std::vector<std::string>{"A R1"});
  std::set<std::string> devices;
  for (const DeviceStatus& d : (*studio)->Snapshot().devices) devices.insert(d.info.id + ":" + d.info.backend);
  // B's sim rig is the V4L2 backend's rig on the simulated camera, its microphones the ALSA
  // backend's device on the simulated interface, and a simulated face tracker.
  EXPECT_EQ(devices, (std::set<std::string>{"house-tc:sim", "A/rig:", "A/mics:alsa", "B/rig:v4l2", "B/mics:alsa", "B/face:sim",
                                            "mocap:vicon-udp", "mocap-sim:sim"}));

  // The sim's microphones ride on the sim's head rig; beside another rig they are a device of
  // their own, with only the audio stream.
  asked.clear();
  auto alone = ParseStudioConfig(R"({"actors": [{"name": "A", "video": {"backend": "bench"}}]})", registry);
  ASSERT_TRUE(alone.ok()) << alone.status();
  alone->root = dir.path();
  auto mixed = BuildStudio(*alone, &clock, registry, nullptr);
  ASSERT_TRUE(mixed.ok()) << mixed.status();
  EXPECT_EQ(asked, std::vector<std::string>{"A "});
  std::map<std::string, std::vector<std::string>> streams;
  for (const DeviceStatus& d : (*mixed)->Snapshot().devices) {
    for (const StreamDescriptor& s : d.info.streams) streams[d.info.id].push_back(s.name);
  }
  EXPECT_EQ(streams["A/mics"], std::vector<std::string>{"A/audio"});
  EXPECT_EQ(streams["A/rig"], std::vector<std::string>{"A/color"});
}

TEST(StudioWiringTest, VideoAndMocapBlocksAreCheckedByTheirBackend) {
  auto msg = [](const std::string& json) { return std::string(ParseStudioConfig(json).status().message()); };
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "video": {"backend": "uvc"}}]})").find("actors[0].video.backend"),
            std::string::npos);
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "video": {"serial": "x"}}]})").find("actors[0].video.serial"),
            std::string::npos);
  EXPECT_NE(msg(R"({"mocap": {"backend": "qualisys"}})").find("mocap.backend"), std::string::npos);
  EXPECT_NE(msg(R"({"mocap": {"port": 70000}})").find("mocap.port"), std::string::npos);
  EXPECT_NE(msg(R"({"mocap": {"host": ""}})").find("mocap.host"), std::string::npos);
  // The sim Tracker's latency is not a key of a real one.
  EXPECT_NE(msg(R"({"mocap": {"backend": "vicon", "port": 51001, "latency_ms": 2}})").find("mocap.latency_ms"),
            std::string::npos);
  EXPECT_NE(msg(R"({"mocap": {"latency_ms": 90}})").find("mocap.latency_ms"), std::string::npos);
  auto vicon = ParseStudioConfig(R"({"mocap": {"backend": "vicon", "host": "0.0.0.0", "port": 51001, "rate": 100},
                                     "house": {"rate": 25}, "actors": [{"name": "A", "color_rate": 50, "depth_rate": 25}]})");
  ASSERT_TRUE(vicon.ok()) << vicon.status();
  EXPECT_EQ(vicon->mocap.block.at("port"), 51001);
  auto endpoint = dynamic_cast<const TypedConfig<ViconEndpoint>*>(vicon->mocap.config.get());
  ASSERT_NE(endpoint, nullptr);
  EXPECT_EQ(endpoint->value.host, "0.0.0.0");
  EXPECT_EQ(endpoint->value.port, 51001);
  EXPECT_EQ(vicon->mocap_rate, (Rational{100, 1}));
  EXPECT_EQ(vicon->house_rate.ToString(), "25");
}

}  // namespace
}  // namespace duet
