// duet.v1.Monitor over an in-process channel on a simulated studio: meters at 20 a second per
// actor for every microphone, stamped with the timecode of their samples; the house timecode
// ten times a second; watchers that never slow capture.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <thread>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/config.h"
#include "daemon/core/finalize.h"
#include "daemon/core/live_mic.h"
#include "daemon/core/manifest.h"
#include "daemon/core/recorder.h"
#include "daemon/service/monitor_service.h"
#include "daemon/service/studio_service.h"
#include "duet/v1/monitor.grpc.pb.h"
#include "sim/burnin.h"
#include "sim/sim.h"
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

// What a console hears is what the take recorded: A's main microphone from WatchAudio, placed by
// its chunks' house positions, against the BWF resampled to 16 kHz over the same house range.
TEST_F(MonitorTest, ListenedAudioIsTheRecordedAudioAtTheSameTimecode) {
  grpc::ClientContext ctx;
  v1::WatchAudioRequest req;
  req.set_actor("A");
  req.set_mic("main");
  auto reader = stub_->WatchAudio(&ctx, req);
  std::vector<v1::AudioChunk> chunks;
  std::thread collect([&] {
    v1::AudioChunk c;
    while (reader->Read(&c)) chunks.push_back(c);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ASSERT_TRUE(studio_->Arm({.slate = "listen"}).ok());
  auto take = studio_->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok());
  ASSERT_TRUE(studio_->StopTake({.after_seconds = 2.0}).ok());
  const TakeInfo done = studio_->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  ctx.TryCancel();
  collect.join();
  reader->Finish();
  ASSERT_GT(chunks.size(), 40u);

  // The listened stream, one sample per 16 kHz tick on the house line (chunks are contiguous).
  const double fps = studio_->house().rate().fps();
  const double first_pos = chunks.front().house_frame_position();
  std::vector<double> heard;
  for (const v1::AudioChunk& c : chunks) {
    EXPECT_EQ(c.sample_rate(), 16000u);
    EXPECT_LE(c.pcm_s16le().size(), 1600u);  // at most 50 ms
    const double expect_pos = first_pos + static_cast<double>(heard.size()) * fps / 16000;
    ASSERT_NEAR(c.house_frame_position(), expect_pos, 0.01) << "chunks not contiguous";
    for (size_t i = 0; i + 1 < c.pcm_s16le().size(); i += 2) {
      heard.push_back(static_cast<int16_t>(static_cast<uint8_t>(c.pcm_s16le()[i]) |
                                           static_cast<uint8_t>(c.pcm_s16le()[i + 1]) << 8));
    }
  }
  // The recording: 2 s of the microphone's own samples from the start frame, resampled by 3:1
  // as the monitor does. Both then run on the microphone's own clock (the sim's microphones
  // drift), so they are aligned by device sample index: the WAV's first sample is
  // first_device_index, and the first chunk's capture time maps back through the stream's clock
  // fit to the device sample it began at.
  const TakeManifest m = ReadManifest(done.path).value();
  const StreamRecord* mic = nullptr;
  for (const StreamRecord& r : m.streams) {
    if (r.name == "A/mic/main") mic = &r;
  }
  ASSERT_NE(mic, nullptr);
  const ClockFitRecord& fit = mic->clock_fit;
  const double heard_device0 =
      fit.x0 + (static_cast<double>(chunks.front().capture_monotonic_ns()) - fit.y0_ns) / fit.slope_ns;
  std::vector<int32_t> wav = ReadWavSamples(done.path + "/A/main.wav", nullptr).value();
  // On the listener's 16 kHz grid: skip the 0-2 samples that put the WAV's first kept sample on
  // one of its 3:1 phases (the comparison is at whole 16 kHz samples).
  const int64_t skip = (((std::llround(heard_device0) - mic->first_device_index) % 3) + 3) % 3;
  wav.erase(wav.begin(), wav.begin() + skip);
  wav.resize(wav.size() - wav.size() % 3);
  auto recorded = ConformAudio(wav, static_cast<int64_t>(wav.size() / 3)).value();
  const double offset = (static_cast<double>(mic->first_device_index + skip) - heard_device0) / 3;  // into `heard`
  auto correlation = [&](int lag) {
    double sxy = 0, sxx = 0, syy = 0;
    for (size_t j = 1600; j + 1600 < recorded.size(); ++j) {
      const auto h = static_cast<int64_t>(std::llround(offset + static_cast<double>(j))) + lag;
      if (h < 0 || h >= static_cast<int64_t>(heard.size())) continue;
      const double x = heard[static_cast<size_t>(h)], y = static_cast<double>(recorded[j]) / 65536.0;
      sxy += x * y;
      sxx += x * x;
      syy += y * y;
    }
    return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
  };
  int best = -99;
  double best_r = -1;
  for (int lag = -8; lag <= 8; ++lag) {
    if (const double r = correlation(lag); r > best_r) {
      best_r = r;
      best = lag;
    }
  }
  std::string around;
  for (int lag = -3; lag <= 3; ++lag) around += " " + std::to_string(lag) + ":" + std::to_string(correlation(lag));
  std::fprintf(stderr, "listen: offset %.3f%s\n", offset, around.c_str());
  EXPECT_EQ(best, 0) << "correlation " << best_r << " offset " << offset << around;
  EXPECT_GT(best_r, 0.99);
}

TEST_F(MonitorTest, ListeningToAnUnknownMicrophoneIsRefused) {
  grpc::ClientContext ctx;
  v1::WatchAudioRequest req;
  req.set_actor("C");
  auto reader = stub_->WatchAudio(&ctx, req);
  v1::AudioChunk c;
  EXPECT_FALSE(reader->Read(&c));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// Every color preview shows the frame its numbers say: the camera's burnt-in frame number and
// house frame, read off the downscaled JPEG, equal the update's stream frame and timecode.
TEST_F(MonitorTest, FacePreviewsShowTheFrameTheirTimecodeNames) {
  grpc::ClientContext ctx;
  v1::WatchFaceRequest req;
  req.set_actor("A");
  auto reader = stub_->WatchFace(&ctx, req);
  std::map<std::string, int> kinds;
  std::map<std::string, int64_t> last_capture;
  int64_t min_spacing_ns = kNsPerSecond;
  v1::FaceUpdate u;
  const int64_t day = studio_->house().rate().frames_per_day();
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2) && reader->Read(&u)) {
    EXPECT_EQ(u.actor(), "A");
    ASSERT_TRUE(u.has_timecode());
    const std::string kind = u.has_color() ? "color" : u.has_depth() ? "depth" : "weights";
    if (kinds[kind]++ > 0) min_spacing_ns = std::min(min_spacing_ns, u.capture_monotonic_ns() - last_capture[kind]);
    last_capture[kind] = u.capture_monotonic_ns();
    if (u.has_color()) {
      const v1::PreviewImage& img = u.color();
      EXPECT_EQ(img.source_width(), 512u);
      EXPECT_LE(img.width(), 320u);
      int w = 0, h = 0;
      auto luma = sim::DecodeJpegToGrey(img.jpeg(), &w, &h);
      ASSERT_TRUE(luma.ok()) << luma.status();
      ASSERT_EQ(static_cast<uint32_t>(w), img.width());
      const sim::BurntNumbers burnt =
          sim::ReadBurnIn(luma->data(), w, w, sim::kBurnBlock * static_cast<double>(w) / img.source_width());
      EXPECT_EQ(burnt.stream_frame, static_cast<uint32_t>(u.stream_frame()));
      EXPECT_EQ(static_cast<int64_t>(burnt.house_frame) % day, u.timecode().frame());
    } else if (u.has_depth()) {
      EXPECT_EQ(u.depth().source_width(), 64u);
      EXPECT_LT(u.depth().legend_min_mm(), u.depth().legend_max_mm());
      int w = 0, h = 0;
      ASSERT_TRUE(sim::DecodeJpegToGrey(u.depth().jpeg(), &w, &h).ok());
      EXPECT_EQ(h, 48);
    } else {
      ASSERT_TRUE(u.has_weights());
      EXPECT_EQ(u.weights().blendshapes_size(), 52);
      EXPECT_EQ(u.weights().left_eye_size(), 3);
      for (float b : u.weights().blendshapes()) {
        EXPECT_GE(b, 0.0f);
        EXPECT_LE(b, 1.0f);
      }
    }
    EXPECT_EQ(u.dropped_before(), 0u);
  }
  ctx.TryCancel();
  reader->Finish();
  // 15 a second of each (less the first one's wait).
  for (const char* k : {"color", "depth", "weights"}) {
    EXPECT_GE(kinds[k], 26) << k;
    EXPECT_LE(kinds[k], 31) << k;
  }
  EXPECT_GE(min_spacing_ns, 50 * kNsPerMs);
}

TEST_F(MonitorTest, AFaceWatcherGetsTheRateItAsksFor) {
  grpc::ClientContext ctx;
  v1::WatchFaceRequest req;
  req.set_actor("B");
  req.set_fps(5);
  auto reader = stub_->WatchFace(&ctx, req);
  int colors = 0;
  v1::FaceUpdate u;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2) && reader->Read(&u)) {
    if (u.has_color()) ++colors;
  }
  ctx.TryCancel();
  reader->Finish();
  EXPECT_GE(colors, 8);
  EXPECT_LE(colors, 11);
}

TEST_F(MonitorTest, FaceRequestsForNobodyOrANegativeRateAreRefused) {
  for (const auto& [actor, fps] : std::vector<std::pair<std::string, double>>{{"C", 0}, {"A", -1}}) {
    grpc::ClientContext ctx;
    v1::WatchFaceRequest req;
    req.set_actor(actor);
    req.set_fps(fps);
    auto reader = stub_->WatchFace(&ctx, req);
    v1::FaceUpdate u;
    EXPECT_FALSE(reader->Read(&u));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT) << actor << " " << fps;
  }
}

// The roots where the simulated actors stand: A at x_bvh = -100 cm (Vicon +1000 mm), B at +100 cm
// (Vicon -1000 mm), hips about 93 cm up, facing each other (A's heading +90 with up to 12 degrees
// of turning while it speaks, B's -90).
TEST_F(MonitorTest, MocapRootsAreWhereTheActorsStand) {
  grpc::ClientContext ctx;
  auto reader = stub_->WatchMocap(&ctx, {});
  v1::MocapStatus m;
  int n = 0;
  double achieved = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2) && reader->Read(&m)) {
    ++n;
    ASSERT_TRUE(m.has_timecode());
    EXPECT_EQ(m.nominal_hz(), 120);
    achieved = m.achieved_hz();
    ASSERT_EQ(m.actors_size(), 2);
    for (const v1::ActorRoot& r : m.actors()) {
      ASSERT_TRUE(r.tracked()) << r.actor();
      const double side = r.actor() == "A" ? 1 : -1;
      EXPECT_NEAR(r.x_mm(), side * 1000, 20) << r.actor();
      EXPECT_NEAR(r.z_mm(), 930, 10) << r.actor();
      EXPECT_NEAR(r.heading_deg(), side * 90, 15) << r.actor();
      EXPECT_EQ(r.segments_visible(), 19u);
      EXPECT_EQ(r.segments_expected(), 19u);
    }
  }
  ctx.TryCancel();
  reader->Finish();
  EXPECT_GE(n, 50);  // 30 a second
  EXPECT_LE(n, 62);
  EXPECT_NEAR(achieved, 120, 12);
}

TEST_F(MonitorTest, TimecodeNamesItsSource) {
  grpc::ClientContext ctx;
  auto reader = stub_->WatchTimecode(&ctx, {});
  v1::TimecodeStatus s;
  ASSERT_TRUE(reader->Read(&s));
  EXPECT_EQ(s.source(), "sim");
  EXPECT_FALSE(s.has_source_level());  // only LTC has a level
  ctx.TryCancel();
  reader->Finish();
}

// A microphone pair that plays a known script, paced like an interface (10 ms periods on the
// system clock, each stamped when it was captured): main a 1 kHz sine at -17 dBFS peak (-20 dBFS
// RMS) and backup one at -30 dBFS until 8 s, then main a full-scale square for 0.2 s (every
// sample clips), then main muted.
class ToneMics final : public Device {
 public:
  static constexpr int kRate = 48000;
  static constexpr int64_t kClipAt = 8 * kRate, kMuteAt = kClipAt + kRate / 5;
  ToneMics() {
    info_.id = "T/mics";
    info_.kind = "microphones";
    info_.backend = "test-tone";
    StreamDescriptor d;
    d.name = "T/mic";
    d.kind = StreamKind::kAudio;
    d.actor = "T";
    d.device_id = info_.id;
    d.rate = {kRate, 1};
    d.format = "s32";
    d.channel_names = {"main", "backup"};
    info_.streams.push_back(d);
  }
  ~ToneMics() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(const StreamOutputs& outputs) override {
    auto out = outputs.For("T/mic");
    if (!out.ok()) return out.status();
    t0_ = SystemClock::Get()->Now();
    thread_ = std::thread([this, o = *out] { Run(o); });
    return absl::OkStatus();
  }
  void Stop() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  MonoNs t0() const { return t0_; }

 private:
  void Run(StreamOutput* out) {
    const double main_amp = std::pow(10.0, -17.0 / 20) * 2147483647.0, backup_amp = std::pow(10.0, -30.0 / 20) * 2147483647.0;
    for (int64_t k = 0; !stop_; ++k) {
      const MonoNs at = t0_ + k * 10 * kNsPerMs;
      std::this_thread::sleep_until(std::chrono::steady_clock::time_point(std::chrono::nanoseconds(at + 10 * kNsPerMs)));
      auto a = std::make_shared<CapturedAudio>();
      a->first_sample = k * kRate / 100;
      a->timestamp_ns = at;
      a->channels = 2;
      std::vector<int32_t> values(2 * kRate / 100);
      for (int64_t i = 0; i < kRate / 100; ++i) {
        const int64_t n = a->first_sample + i;
        const double phase = 2 * std::numbers::pi * 1000.0 * static_cast<double>(n) / kRate;
        int32_t main = 0;
        if (n < kClipAt) {
          main = static_cast<int32_t>(std::lround(main_amp * std::sin(phase)));
        } else if (n < kMuteAt) {
          main = (n / 24) % 2 == 0 ? 2147483647 : -2147483647;
        }
        values[static_cast<size_t>(2 * i)] = main;
        values[static_cast<size_t>(2 * i + 1)] = static_cast<int32_t>(std::lround(backup_amp * std::sin(phase)));
      }
      a->SetInt32Samples(values);
      out->PushAudio(std::move(a));
    }
  }
  DeviceInfo info_;
  MonoNs t0_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Meters end to end, through the studio's capture ring, the monitor and gRPC: the sine reads
// -20 dBFS RMS and -17 dBFS peak, the burst counts its clipped samples, and the live flag moves
// to the backup once main has been silent for the live-mic rule's 0.5 s.
// The console's LIVE flag is the take's own choice: A's main microphone goes dead for 1.5 s in
// the middle of a take, the take's selector hands LIVE to the backup and back, and every meter
// window of the take names as live the microphone export/A.wav takes its samples from there.
TEST(MonitorLiveMicTest, TheConsoleShowsLiveTheMicrophoneTheExportTakes) {
  testing::TempDir dir;
  std::shared_ptr<sim::SimWorld> world;
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(testing::SmallStudioConfig(dir.path()), 1.0, &world);
  ASSERT_NE(studio, nullptr);
  auto meters = studio->monitor()->meters().Subscribe(100000);
  ASSERT_TRUE(studio->Arm({.slate = "livemic"}).ok());
  auto take = studio->StartTake(std::nullopt, 200);
  ASSERT_TRUE(take.ok()) << take.status();
  const int64_t s = *take->start_frame;
  const double fps = studio->house().rate().fps();
  const auto true_time = [&](double seconds) { return world->TrueTimeOfHouseFrame(static_cast<double>(s) + seconds * fps); };
  world->ScheduleMainMicDead(0, true_time(1.0), true_time(2.5));
  ASSERT_TRUE(studio->StopTake({.after_seconds = 6.0}).ok());
  const TakeInfo done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  std::vector<MeterUpdate> windows;
  while (auto u = meters->Pop(nullptr)) {
    if (u->actor == "A") windows.push_back(*u);
  }
  studio->monitor()->meters().Unsubscribe(meters);

  const TakeManifest m = ReadManifest(done.path).value();
  const StreamRecord* main = nullptr;
  for (const StreamRecord& r : m.streams) {
    if (r.name == "A/mic/main") main = &r;
  }
  ASSERT_NE(main, nullptr);
  std::vector<LiveMicSwitch> switches;
  for (const LiveMicRecord& r : m.live_mic) {
    if (r.actor == "A") switches.push_back({r.at_sample, r.mic, r.reason});
  }
  const std::vector<MicStretch> plan = LiveMicPlan(true, true, switches);
  ASSERT_EQ(plan.size(), 3u) << "main, backup while main was dead, main again";
  EXPECT_EQ(plan[1].mic, "backup");
  const auto planned = [&](int64_t offset) {
    std::string mic = plan[0].mic;
    for (const MicStretch& st : plan) {
      if (st.from_sample <= offset) mic = st.mic;
    }
    return mic;
  };
  int compared = 0, backup_live = 0;
  for (const MeterUpdate& u : windows) {
    const int64_t offset = u.first_sample - main->first_device_index;
    if (offset < 0 || offset + u.samples > main->count) continue;  // outside the take
    ASSERT_EQ(u.mics.size(), 2u);
    const std::string shown = u.mics[0].live ? u.mics[0].mic : u.mics[1].mic;
    EXPECT_NE(u.mics[0].live, u.mics[1].live);
    EXPECT_EQ(shown, planned(offset)) << "window at file sample " << offset;
    ++compared;
    if (shown == "backup") ++backup_live;
  }
  EXPECT_GE(compared, 110);  // 6 s of 50 ms windows
  EXPECT_GE(backup_live, 20);

  // The export holds the backup's sound where the console showed the backup live: loud, where
  // A/main.wav holds the dead main's noise floor.
  const std::vector<int32_t> main_wav = ReadWavSamples(done.path + "/A/main.wav", nullptr).value();
  const std::vector<int32_t> exported = ReadWavSamples(done.path + "/export/A.wav", nullptr).value();
  const auto rms_dbfs = [](const std::vector<int32_t>& v, int64_t from, int64_t to) {
    double sum2 = 0;
    for (int64_t i = from; i < to; ++i) sum2 += std::pow(static_cast<double>(v[static_cast<size_t>(i)]) / 2147483648.0, 2);
    return 10 * std::log10(sum2 / static_cast<double>(to - from) + 1e-30);
  };
  // Main was dead for 1.5 s, the backup live from half a second into it: well inside the rest.
  const int64_t from = plan[1].from_sample + 2400, to = plan[1].from_sample + 40800;
  ASSERT_GT(plan[2].from_sample, to);
  EXPECT_LT(rms_dbfs(main_wav, from, to), -80);
  EXPECT_GT(rms_dbfs(exported, from, to), -50);
  studio->Shutdown();
}

TEST(MonitorMetersTest, MetersFollowAKnownSignalThroughTheWholePath) {
  testing::TempDir dir;
  auto built = BuildStudio(testing::SmallStudioConfig(dir.path()), SystemClock::Get());
  ASSERT_TRUE(built.ok()) << built.status();
  std::unique_ptr<Studio> studio = std::move(*built);
  auto tone = std::make_unique<ToneMics>();
  ToneMics* mics = tone.get();
  studio->AddDevice(std::move(tone));
  ASSERT_TRUE(studio->Start().ok());
  ASSERT_TRUE(studio->WaitForLock(5000).ok());
  MonitorService service(studio.get());
  grpc::ServerBuilder builder;
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  auto stub = v1::Monitor::NewStub(server->InProcessChannel({}));
  grpc::ClientContext ctx;
  auto reader = stub->WatchMeters(&ctx, {});
  v1::Meters m;
  int sine = 0, after_mute = 0;
  uint64_t clips_before = 0, clips_after = 0;
  while (reader->Read(&m)) {
    if (m.actor() != "T") continue;
    ASSERT_EQ(m.mics_size(), 2);
    // Where in the script the window lies, by its capture time (the clock fit is within a
    // millisecond or so of the stamps: the windows near a change are left out).
    const double t = static_cast<double>(m.capture_monotonic_ns() - mics->t0()) / 1e9;
    const v1::MicMeter& main = m.mics(0);
    if (t > 1.0 && t < 7.9) {
      ++sine;
      EXPECT_NEAR(main.rms_dbfs(), -20, 0.5) << t;
      EXPECT_NEAR(main.peak_dbfs(), -17, 0.5) << t;
      EXPECT_NEAR(m.mics(1).rms_dbfs(), -33, 0.5) << t;
      EXPECT_TRUE(main.live()) << t;
      EXPECT_EQ(main.clips(), 0u) << t;
      clips_before = main.clips();
    }
    if (t > 8.3) clips_after = main.clips();
    if (t > 8.9) {
      ++after_mute;
      EXPECT_LE(main.rms_dbfs(), -100) << t;
      EXPECT_FALSE(main.live()) << t;
      EXPECT_TRUE(m.mics(1).live()) << t;
    }
    if (t > 10) break;
  }
  ctx.TryCancel();
  while (reader->Read(&m)) {
  }
  reader->Finish();
  EXPECT_GT(sine, 60);         // 20 a second
  EXPECT_GT(after_mute, 15);
  // Every sample of the 0.2 s burst clips.
  EXPECT_EQ(clips_after - clips_before, static_cast<uint64_t>(ToneMics::kMuteAt - ToneMics::kClipAt));
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  studio->Shutdown();
}

// One console's stream in the crowd test: what it saw and how it ended.
struct Watcher {
  std::string what;
  grpc::ClientContext ctx;
  std::thread thread;
  int64_t messages = 0, dropped = 0, gaps = 0;
  std::string first_gap;
  grpc::Status status;
};

// Reads until the stream ends; `gap` says what is wrong with a message after `previous` (empty:
// it follows on).
template <typename Msg>
void Follow(Watcher* w, std::unique_ptr<grpc::ClientReader<Msg>> reader,
            std::function<std::string(const Msg& previous, const Msg& m)> gap) {
  Msg previous, m;
  while (reader->Read(&m)) {
    w->dropped += static_cast<int64_t>(m.dropped_before());
    if (w->messages++ > 0) {
      if (std::string g = gap(previous, m); !g.empty()) {
        if (w->gaps++ == 0) w->first_gap = g;
      }
    }
    previous = m;
  }
  w->status = reader->Finish();
}

std::string Spacing(int64_t previous_ns, int64_t ns, int64_t most_ns) {
  if (ns <= previous_ns || ns - previous_ns > most_ns) {
    return absl::StrCat((ns - previous_ns) / 1000000, " ms after the one before");
  }
  return "";
}

// Sixteen consoles over TCP while a take records, one of which never reads: the take loses
// nothing, the fifteen readers see no gap, and the stalled one is ended with RESOURCE_EXHAUSTED
// after it has stayed full for the slow limit (5 s), its queue dropped.
TEST(MonitorCrowdTest, SixteenWatchersOneStalledNeverTouchCapture) {
  testing::TempDir dir;
  // Calm, so that every frame and sample is there to count.
  StudioConfig config = testing::SmallStudioConfig(dir.path(), R"({"sim": {"calm": true}})");
  auto studio = testing::StartLockedStudio(config);
  ASSERT_NE(studio, nullptr);
  MonitorService service(studio.get());
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  ASSERT_NE(server, nullptr);
  int console = 0;
  auto stub = [&] {
    grpc::ChannelArguments args;
    args.SetInt("duet.console", ++console);  // a connection of its own, as separate consoles have
    return v1::Monitor::NewStub(
        grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", port), grpc::InsecureChannelCredentials(), args));
  };
  std::vector<std::unique_ptr<v1::Monitor::Stub>> stubs;
  std::vector<std::unique_ptr<Watcher>> watchers;
  auto add = [&](const std::string& what, auto body) {
    stubs.push_back(stub());
    watchers.push_back(std::make_unique<Watcher>());
    Watcher* w = watchers.back().get();
    w->what = what;
    // Sixteen channels connect at once; a connect that fails transiently (seen once in CI:
    // UNAVAILABLE before the first byte) waits and retries, as a console would, instead of
    // failing the watch. The end of the test cancels every context, so nothing waits forever.
    w->ctx.set_wait_for_ready(true);
    w->thread = std::thread([w, s = stubs.back().get(), body] { body(w, s); });
  };
  for (int i = 0; i < 5; ++i) {
    add("meters", [](Watcher* w, v1::Monitor::Stub* s) {
      // Per actor, one 50 ms window after the other.
      std::map<std::string, int64_t> last;
      Follow<v1::Meters>(w, s->WatchMeters(&w->ctx, {}), [&last](const v1::Meters&, const v1::Meters& m) {
        int64_t& l = last[m.actor()];
        const std::string g = l == 0 ? "" : Spacing(l, m.capture_monotonic_ns(), 60 * kNsPerMs);
        l = m.capture_monotonic_ns();
        return g;
      });
    });
  }
  for (const char* actor : {"A", "B", "A"}) {
    add(absl::StrCat("audio ", actor), [actor](Watcher* w, v1::Monitor::Stub* s) {
      v1::WatchAudioRequest req;
      req.set_actor(actor);
      req.set_mic("main");
      const double fps = 30;
      Follow<v1::AudioChunk>(w, s->WatchAudio(&w->ctx, req), [fps](const v1::AudioChunk& p, const v1::AudioChunk& m) {
        const double expect = p.house_frame_position() + static_cast<double>(p.pcm_s16le().size() / 2) * fps / 16000;
        return std::abs(m.house_frame_position() - expect) < 0.01 ? "" : absl::StrCat("at ", m.house_frame_position(), " not ", expect);
      });
    });
  }
  for (const char* actor : {"A", "B", "A", "B"}) {
    add(absl::StrCat("face ", actor), [actor](Watcher* w, v1::Monitor::Stub* s) {
      v1::WatchFaceRequest req;
      req.set_actor(actor);
      std::map<int, int64_t> last;
      Follow<v1::FaceUpdate>(w, s->WatchFace(&w->ctx, req), [&last](const v1::FaceUpdate&, const v1::FaceUpdate& m) {
        int64_t& l = last[static_cast<int>(m.content_case())];
        const std::string g = l == 0 ? "" : Spacing(l, m.capture_monotonic_ns(), 2 * kNsPerSecond / 15);
        l = m.capture_monotonic_ns();
        return g;
      });
    });
  }
  for (int i = 0; i < 2; ++i) {
    add("mocap", [](Watcher* w, v1::Monitor::Stub* s) {
      Follow<v1::MocapStatus>(w, s->WatchMocap(&w->ctx, {}), [](const v1::MocapStatus& p, const v1::MocapStatus& m) {
        return Spacing(p.capture_monotonic_ns(), m.capture_monotonic_ns(), 2 * kNsPerSecond / 30);
      });
    });
  }
  add("timecode", [](Watcher* w, v1::Monitor::Stub* s) {
    Follow<v1::TimecodeStatus>(w, s->WatchTimecode(&w->ctx, {}), [](const v1::TimecodeStatus& p, const v1::TimecodeStatus& m) {
      return Spacing(p.capture_monotonic_ns(), m.capture_monotonic_ns(), 250 * kNsPerMs);
    });
  });
  ASSERT_EQ(watchers.size(), 15u);
  // However an assertion below ends the test, the readers are stopped and joined.
  struct JoinAll {
    std::vector<std::unique_ptr<Watcher>>* watchers;
    ~JoinAll() {
      for (auto& w : *watchers) {
        if (!w->thread.joinable()) continue;
        w->ctx.TryCancel();
        w->thread.join();
      }
    }
  } join_all{&watchers};
  // The sixteenth asks for A's face and never reads. Its channel does not grow its flow-control
  // window (no BDP probing), so its 64 KiB fill in a second or two, as a slow link's would.
  grpc::ChannelArguments stalled_args;
  stalled_args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  auto stalled_stub = v1::Monitor::NewStub(
      grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", port), grpc::InsecureChannelCredentials(), stalled_args));
  grpc::ClientContext stalled_ctx;
  v1::WatchFaceRequest stalled_req;
  stalled_req.set_actor("A");
  auto stalled = stalled_stub->WatchFace(&stalled_ctx, stalled_req);

  std::this_thread::sleep_for(std::chrono::seconds(1));
  ASSERT_TRUE(studio->Arm({.slate = "crowd"}).ok());
  auto take = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_TRUE(studio->StopTake({.after_seconds = 4.0}).ok());
  const TakeInfo done = studio->WaitForTake(take->id, 30000).value();
  ASSERT_EQ(done.state, TakeState::kComplete) << done.failure;
  // Every stream exact: nothing lost, nothing duplicated, nothing in a gap.
  const TakeManifest m = ReadManifest(done.path).value();
  ASSERT_FALSE(m.streams.empty());
  for (const StreamRecord& r : m.streams) {
    if (r.kind == "audio") {
      // Each microphone in its own samples: the expected count at the nominal rate, off by its
      // clock's drift (50 ppm at most in the calm studio).
      EXPECT_NEAR(static_cast<double>(r.count), static_cast<double>(r.expected_count), r.expected_count * 60e-6 + 1) << r.name;
    } else {
      EXPECT_EQ(r.count, r.expected_count) << r.name;
    }
    EXPECT_TRUE(r.gaps.empty()) << r.name << ": " << r.gaps.size() << " gaps";
    for (const auto& [cause, n] : r.drops) EXPECT_EQ(n, 0) << r.name << " " << cause;
  }

  // The stalled console is ended for being slow, and then learns why.
  FanOut<FaceItem>* face_a = studio->monitor()->face("A");
  for (int i = 0; i < 200 && face_a->ended_total() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(face_a->ended_total(), 1u);
  v1::FaceUpdate u;
  int64_t drained = 0;
  while (stalled->Read(&u)) ++drained;
  const grpc::Status stalled_status = stalled->Finish();
  EXPECT_EQ(stalled_status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << stalled_status.error_message();
  std::fprintf(stderr, "stalled console: %lld messages held in transit, then: %s\n", static_cast<long long>(drained),
               stalled_status.error_message().c_str());

  for (auto& w : watchers) w->ctx.TryCancel();
  for (auto& w : watchers) {
    w->thread.join();
    std::fprintf(stderr, "%-8s %lld messages\n", w->what.c_str(), static_cast<long long>(w->messages));
    EXPECT_EQ(w->status.error_code(), grpc::StatusCode::CANCELLED) << w->what << ": " << w->status.error_message();
    EXPECT_EQ(w->dropped, 0) << w->what;
    EXPECT_EQ(w->gaps, 0) << w->what << ": " << w->first_gap;
    EXPECT_GT(w->messages, 50) << w->what;
  }
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
