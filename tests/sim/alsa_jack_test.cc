// ALSA microphones in real time on jackd's dummy driver: an overrun forced by stalling Duet's
// own capture thread longer than the ALSA buffer is a gap in the sample counter equal to what
// was lost. The backup channel carries the JACK source's LTC (continuous, one generator), so the
// test reads the truth from the samples themselves: the LTC frames after the gap must sit where
// the frames before it put them.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <thread>

#include "duet/time/clock_fit.h"
#include "duet/time/sample_index.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/device_log.h"
#include "daemon/core/house_clock.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/alsa_mics.h"
#include "duet/drivers/timecode_devices.h"
#include "daemon/config.h"
#include "daemon/replay/replay.h"
#include "sim/sim.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/audio_collector.h"
#include "tests/support/service_take.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

using testing::AudioCollector;

bool Installed(const char* tool) {
  return testing::Run(std::string("command -v ") + tool).exit_code == 0;
}

bool WaitFor(const std::string& command) {
  for (int i = 0; i < 100; ++i) {
    if (testing::Run(command).exit_code == 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

// jackd's dummy driver (48 kHz, 480-frame periods) with the ALSA PCMs of every test here in a
// private HOME (one config for all: alsa-lib reads it once per process), and one python JACK
// client from tests/sim/jack_studio.py; both stopped when the test ends.
class AlsaJackTest : public ::testing::Test {
 protected:
  struct Terminating : testing::Child {
    using Child::Child;
    ~Terminating() { Terminate(); }
  };

  // Starts jackd, then the client with `client_args`, and waits for `port`. Empty on success,
  // else what failed.
  std::string StartRig(std::vector<std::string> client_args, const std::string& port) {
    // One fixed name: jackd keeps a registry of servers, which names that come and go would fill.
    const std::string server = "duet_alsa_test";
    setenv("HOME", dir_.path().c_str(), 1);
    setenv("JACK_DEFAULT_SERVER", server.c_str(), 1);
    setenv("JACK_NO_AUDIO_RESERVATION", "1", 1);
    std::ofstream(dir_.File(".asoundrc"))
        << "pcm.duet_mics { type jack capture_ports { 0 duet_studio:a_main 1 duet_studio:ltc } }\n"
        << "pcm.duet_ltc_out { type jack playback_ports { 0 duet_loop:in } }\n"
        << "pcm.duet_ltc_in { type jack capture_ports { 0 duet_loop:out } }\n";
    jackd_ = std::make_unique<Terminating>(
        std::vector<std::string>{"/usr/bin/jackd", "-n", server, "-r", "-d", "dummy", "-r", "48000", "-p", "480"},
        dir_.File("jackd.log"));
    if (!jackd_->ok()) return "jackd did not run";
    if (!WaitFor("jack_lsp")) return "jackd did not start: " + testing::Run("cat " + dir_.File("jackd.log")).output;
    std::vector<std::string> argv = {"/usr/bin/python3", "-W", "ignore",
                                     std::string(DUET_SOURCE_DIR) + "/tests/sim/jack_studio.py"};
    argv.insert(argv.end(), client_args.begin(), client_args.end());
    client_ = std::make_unique<Terminating>(argv, dir_.File("client.log"));
    if (!WaitFor("jack_lsp | grep -q " + port)) return "the JACK client did not start";
    return "";
  }

  testing::TempDir dir_;
  // Declared after dir_, so they stop before it goes; the client before jackd.
  std::unique_ptr<Terminating> jackd_;
  std::unique_ptr<Terminating> client_;

  void TearDown() override {
    client_.reset();
    jackd_.reset();
  }
};

TEST_F(AlsaJackTest, AForcedOverrunIsAGapOfWhatWasLost) {
  if (!Installed("jackd") || !Installed("jack_lsp")) GTEST_SKIP() << "jackd2 not installed";
  const std::string failed = StartRig({"--seconds", "30"}, "duet_studio:ltc");
  ASSERT_EQ(failed, "");

  AlsaMicsConfig config;
  config.actor = "A";
  config.pcm.pcm = "duet_mics";
  config.pcm.format = SampleFormat::kFloatLe;
  auto mics = MakeAlsaMicsDevice(config);
  AudioCollector out;
  StreamOutputs outputs;
  outputs.Bind("A/audio", &out);
  ASSERT_TRUE(mics->Start(outputs).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const int64_t buffer_ms = config.pcm.periods * config.pcm.period_frames * 1000 / config.pcm.rate;
  mics->StallOnceForTest(static_cast<int>(5 * buffer_ms));  // well past the buffer
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  mics->Stop();
  EXPECT_GE(mics->pcm_stats().xruns, 1);

  // The stream as the core numbers it (every audio stream's periods pass a SampleIndexer): the
  // gap is where first_sample jumps.
  SampleIndexer indexer(1e9 / config.pcm.rate);
  std::vector<std::shared_ptr<const CapturedAudio>> blocks;
  for (const auto& raw : out.blocks()) {
    for (auto& p : indexer.Add(raw)) blocks.push_back(std::move(p));
  }
  for (auto& p : indexer.Flush()) blocks.push_back(std::move(p));
  EXPECT_EQ(indexer.stats().overruns, 1);
  ASSERT_GT(blocks.size(), 100u);
  int64_t gap_at = -1, gap = 0, end = blocks.front()->first_sample;
  for (const auto& b : blocks) {
    if (b->first_sample != end) {
      EXPECT_EQ(gap_at, -1) << "one gap expected";
      gap_at = end;
      gap = b->first_sample - end;
    }
    end = b->first_sample + b->frames();
  }
  ASSERT_GT(gap, 0) << "no gap recorded";
  // Decode the LTC channel (backup) at Duet's sample numbers, gap left silent.
  LtcDecoder decoder(48000, 30);
  std::vector<LtcReading> before, after;
  for (const auto& b : blocks) {
    std::vector<float> ltc(static_cast<size_t>(b->frames()));
    const std::vector<int32_t> values = b->Int32Samples();
    for (int64_t i = 0; i < b->frames(); ++i) ltc[static_cast<size_t>(i)] = static_cast<float>(values[static_cast<size_t>(2 * i + 1)] / 2147483648.0);
    for (const LtcReading& r : decoder.Write(ltc.data(), ltc.size(), b->first_sample)) {
      if (r.last_sample < gap_at) before.push_back(r);
      else if (r.first_sample > gap_at + gap + 1600) after.push_back(r);
    }
  }
  ASSERT_GT(before.size(), 20u);
  ASSERT_GT(after.size(), 20u);
  // Frame -> sample line from the frames before the gap; the frames after must lie on it.
  const FrameRate rate = FrameRate::Parse("30").value();
  std::deque<std::pair<int64_t, int64_t>> points;
  for (size_t i = 1; i < before.size(); ++i) points.emplace_back(HouseFrameOf(before[i].fields, rate).value(), before[i].first_sample);
  const LinearMap line = FitLine(points, FitMethod::kLeastSquares).value();
  double worst = 0;
  for (const LtcReading& r : after) {
    const double predicted = line.Map(static_cast<double>(HouseFrameOf(r.fields, rate).value()));
    worst = std::max(worst, std::abs(static_cast<double>(r.first_sample) - predicted));
  }
  std::cout << "overrun: " << gap << " samples recorded as lost; LTC after the gap within " << worst
            << " samples of where it belongs\n";
  // The gap is measured from read-time timestamps on this rig (no htimestamp), the earliest of
  // 64 periods before and 32 after: 1.4-14.6 samples off were measured here (docs/backend-alsa.md).
  // A gap off by a period would be 480.
  EXPECT_LE(worst, 24);
}

// Device logs at the ALSA seam: every snd_pcm_readi() is logged as the PCM gave it (raw bytes in
// its own format, before conversion or channel picking), so the samples the device handed the
// core are exactly what the logged reads hold.
TEST_F(AlsaJackTest, EveryPcmReadIsLoggedAsTheHardwareGaveIt) {
  if (!Installed("jackd") || !Installed("jack_lsp")) GTEST_SKIP() << "jackd2 not installed";
  ASSERT_EQ(StartRig({"--seconds", "30"}, "duet_studio:ltc"), "");
  DeviceLogOptions o;
  o.always = true;
  o.preroll_s = 100;
  DeviceLogHub hub(SystemClock::Get(), o);
  AlsaMicsConfig config;
  config.actor = "A";
  config.pcm.pcm = "duet_mics";
  config.pcm.format = SampleFormat::kFloatLe;
  config.main_channel = 1;  // the LTC channel as main: samples that differ from period to period
  config.backup_channel = 0;
  config.pcm.log = hub.Seam("A/mics", "pcm", kPcmReadSchema);
  auto mics = MakeAlsaMicsDevice(config);
  AudioCollector out;
  StreamOutputs outputs;
  outputs.Bind("A/audio", &out);
  ASSERT_TRUE(mics->Start(outputs).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  mics->Stop();
  auto take = hub.BeginTake(dir_.path(), INT64_MIN).value();
  std::vector<DeviceLogRecord> logs;
  ASSERT_TRUE(take->Finish(INT64_MAX, &logs).ok());
  ASSERT_EQ(logs.size(), 1u);
  EXPECT_EQ(logs[0].file, "devicelog/A/mics.mcap");

  auto map = MappedFile::Open(dir_.File("devicelog/A/mics.mcap")).value();
  auto scan = mcap::Scan(map.view()).value();
  std::vector<int32_t> logged_main;
  int64_t frames = 0;
  for (const mcap::Message& m : scan.messages) {
    devicelog::v1::PcmRead r;
    ASSERT_TRUE(r.ParseFromArray(m.data.data(), static_cast<int>(m.data.size())));
    EXPECT_EQ(r.pcm(), "duet_mics");
    EXPECT_EQ(r.format(), "FLOAT_LE");
    EXPECT_EQ(r.rate(), 48000u);
    ASSERT_GE(r.channels(), 2u);
    ASSERT_EQ(r.payload().size(), static_cast<size_t>(r.frames()) * r.channels() * 4);
    // The jack plugin gives no htimestamp: the read's own count and time stand in.
    if (r.htimestamp_ns() == 0) EXPECT_GT(r.counted_ns(), 0);
    std::vector<int32_t> all(static_cast<size_t>(r.frames()) * r.channels());
    ConvertToInt32(SampleFormat::kFloatLe, reinterpret_cast<const uint8_t*>(r.payload().data()), all.size(), all.data());
    for (int64_t i = 0; i < r.frames(); ++i) logged_main.push_back(all[static_cast<size_t>(i) * r.channels() + 1]);
    frames += r.frames();
  }
  std::vector<int32_t> pushed_main;
  for (const auto& b : out.blocks()) {
    const std::vector<int32_t> values = b->Int32Samples();
    for (int64_t i = 0; i < b->frames(); ++i) pushed_main.push_back(values[static_cast<size_t>(2 * i)]);
  }
  ASSERT_GT(pushed_main.size(), 48000u);
  EXPECT_EQ(static_cast<int64_t>(pushed_main.size()), frames);
  EXPECT_TRUE(logged_main == pushed_main) << "the pushed samples are not the logged reads'";
  int64_t distinct = 0;
  for (size_t i = 1; i < pushed_main.size(); ++i) distinct += pushed_main[i] != pushed_main[i - 1];
  EXPECT_GT(distinct, 1000) << "LTC on the channel";
}

// Replay of a take whose microphones were read through real alsa-lib on jackd: the logged
// snd_pcm_readi() periods go back through the same capture code (conversion, read-time timing,
// the clock fit) and give the same files and take.json as the take that read them.
TEST_F(AlsaJackTest, ReplayOfATakeThroughAlsaGivesTheSameBundle) {
  if (!Installed("jackd") || !Installed("jack_lsp")) GTEST_SKIP() << "jackd2 not installed";
  ASSERT_EQ(StartRig({"--seconds", "60"}, "duet_studio:ltc"), "");
  const std::string text = R"({
    "device_log": true,
    "actors": [
      {"name": "A", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48,
       "mics": {"backend": "alsa", "pcm": "duet_mics", "format": "FLOAT_LE", "channels": {"main": 1, "backup": 0}}},
      {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}
    ]
  })";
  auto config = ParseStudioConfig(text);
  ASSERT_TRUE(config.ok()) << config.status();
  testing::TempDir original, replayed;
  config->root = original.path();
  auto studio = BuildStudio(*config, SystemClock::Get());
  ASSERT_TRUE(studio.ok()) << studio.status();
  ASSERT_TRUE((*studio)->Start().ok());
  ASSERT_TRUE((*studio)->WaitForLock(5000).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  auto take = testing::RecordServiceTake(studio->get(), 2.0, "jack");
  (*studio)->Shutdown();
  ASSERT_TRUE(take.ok()) << take.status();
  ASSERT_EQ(take->state, TakeState::kComplete) << take->failure;
  ASSERT_TRUE(std::filesystem::exists(take->path + "/devicelog/A/mics.mcap"));

  ReplayOptions o;
  o.log_dir = take->path;
  o.root = replayed.path();
  auto r = RunReplay(o);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->takes.size(), 1u);
  EXPECT_EQ(r->takes[0].state, "complete");
  const std::string want = testing::ReplayDigest(take->path).value();
  const std::string got = testing::ReplayDigest(r->takes[0].path).value();
  EXPECT_EQ(got, want) << "original take.json:\n" << testing::ComparableManifest(take->path).value_or("?")
                       << "replayed:\n" << testing::ComparableManifest(r->takes[0].path).value_or("?");
}

// LTC output through real alsa-lib in real time: duet plays house timecode (a simulated
// generator on the system clock) into an ALSA jack PCM, a JACK cable loops it into an ALSA
// capture PCM, and Duet's own LTC input decodes it onto a second house clock, as a camera
// jammed from the output would. The second clock must read the first one's labels.
TEST_F(AlsaJackTest, LtcOutputJamsAReceiverWithHouseTime) {
  if (!Installed("jackd") || !Installed("jack_lsp")) GTEST_SKIP() << "jackd2 not installed";
  const std::string failed = StartRig({"--loop", "--seconds", "30"}, "duet_loop:out");
  ASSERT_EQ(failed, "");

  // The studio's house clock, from a calm simulated generator at 10:00:00:00.
  const FrameRate rate = FrameRate::Parse("30").value();
  sim::WorldConfig wc;
  wc.house.rate = rate;
  sim::Calm(&wc);
  auto world = std::make_shared<sim::SimWorld>(SystemClock::Get(), wc, 10 * 3600 * 30);
  HouseClock house(rate, SystemClock::Get());
  auto generator = sim::MakeSimTimecodeGenerator(world);
  house.SetTimestampKind(generator->info().timestamps);
  ASSERT_TRUE(generator->Start(&house).ok());

  LtcOutputConfig oc;
  oc.pcm = "duet_ltc_out";
  oc.house = rate;
  auto output = MakeLtcOutputDevice(oc);
  ASSERT_TRUE(output->Start(&house).ok());

  PcmConfig in;
  in.pcm = "duet_ltc_in";
  in.channels = 1;
  in.format = SampleFormat::kFloatLe;
  HouseClock jammed(rate, SystemClock::Get());
  auto receiver = MakeLtcTimecodeDevice("ltc-in", in, 0, rate);
  jammed.SetTimestampKind(receiver->info().timestamps);
  ASSERT_TRUE(receiver->Start(&jammed).ok());

  std::this_thread::sleep_for(std::chrono::seconds(8));
  const MonoNs t = SystemClock::Get()->Now() - kNsPerSecond;
  const auto ours = house.FrameAt(t);
  const auto theirs = jammed.FrameAt(t);
  const LtcOutputStats stats = output->stats();
  // The level WatchTimecode shows while LTC decodes, as the receiver heard it.
  const std::optional<double> level = receiver->SignalLevelDbfs();
  receiver->Stop();
  output->Stop();
  generator->Stop();
  ASSERT_TRUE(ours.has_value());
  ASSERT_TRUE(theirs.has_value()) << "the LTC output was never decoded";
  EXPECT_EQ(jammed.lock(), LockState::kLocked);
  ASSERT_TRUE(level.has_value());
  EXPECT_NEAR(*level, oc.volume_dbfs, 3);
  const double offset_ms = (*theirs - *ours) * 1000.0 / 30.0;
  std::printf("LTC output: the jammed clock reads %+.2f ms from the house clock (%lld frames, %lld nudges, %lld re-jams)\n",
              offset_ms, static_cast<long long>(stats.frames), static_cast<long long>(stats.nudges),
              static_cast<long long>(stats.rejams));
  // The same label on every frame: within half a frame, whatever the loop's latency.
  EXPECT_LT(std::abs(offset_ms), 1000.0 / 30.0 / 2);
  EXPECT_GT(stats.frames, 150);
  EXPECT_EQ(stats.rejams, 0);
}

}  // namespace
}  // namespace duet
