// LTC through real alsa-lib: the ltc house-timecode backend reads a PCM defined with ALSA's
// `file` plugin (its infile replaces what a null slave captures). That plugin is not paced, so
// this checks the decoding path through alsa-lib, not timing; real-time pacing needs jackd's
// dummy driver (docs/backend-ltc.md).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>

#include "daemon/bundle/bwf.h"
#include "duet/drivers/alsa_mics.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/registry.h"
#include "tests/support/audio_collector.h"
#include "tests/support/ltc_signal.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

class Collector final : public TimecodeOutput {
 public:
  void PushTimecode(int64_t frame, MonoNs t) override {
    std::lock_guard<std::mutex> lock(mu_);
    frames_.emplace_back(frame, t);
  }
  std::vector<std::pair<int64_t, MonoNs>> frames() const {
    std::lock_guard<std::mutex> lock(mu_);
    return frames_;
  }

 private:
  mutable std::mutex mu_;
  std::vector<std::pair<int64_t, MonoNs>> frames_;
};

// Writes `samples` as S24_3LE mono and points HOME/.asoundrc's pcm.duet_ltc at it.
void DefineFilePcm(const testing::TempDir& dir, const std::vector<float>& samples) {
  std::ofstream raw(dir.File("ltc.raw"), std::ios::binary);
  for (float f : samples) {
    const int32_t v = static_cast<int32_t>(std::lrint(f * 8388607.0));
    const char b[3] = {static_cast<char>(v & 0xFF), static_cast<char>((v >> 8) & 0xFF), static_cast<char>((v >> 16) & 0xFF)};
    raw.write(b, 3);
  }
  std::ofstream rc(dir.File(".asoundrc"));
  rc << "pcm.duet_ltc {\n  type file\n  slave.pcm \"null\"\n  file \"/dev/null\"\n  infile \""
     << dir.File("ltc.raw") << "\"\n  format \"raw\"\n}\n";
  setenv("HOME", dir.path().c_str(), 1);
}

TEST(AlsaLtcTest, DecodesEveryFrameThroughAlsaLib) {
  testing::TempDir dir;
  const FrameRate rate = FrameRate::Parse("29.97df").value();
  const int64_t first = Timecode::Parse("00:00:58;00", rate).value().frames();
  const int frames = 150;  // across 00:01:00;02
  const double spf = 48000.0 * 1001 / 30000;
  std::vector<float> signal = testing::SynthesizeLtc(rate, first, frames, 480.5, spf);
  DefineFilePcm(dir, signal);

  PcmConfig pcm;
  pcm.pcm = "duet_ltc";
  pcm.channels = 1;
  pcm.format = SampleFormat::kS24_3Le;
  auto device = MakeLtcTimecodeDevice("house-tc", pcm, 0, rate);
  Collector out;
  ASSERT_TRUE(device->Start(&out).ok());
  for (int i = 0; i < 200 && out.frames().size() < static_cast<size_t>(frames - 3); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  device->Stop();
  const auto got = out.frames();
  // Every frame from lock on, in order, none missing: lock takes the first frames (the first is
  // dropped, as libltc's first offset can be a period off), the rest all arrive.
  ASSERT_GE(got.size(), static_cast<size_t>(frames - 3));
  EXPECT_LE(got.front().first - first, 2);
  EXPECT_EQ(got.back().first, first + frames - 1);
  for (size_t i = 1; i < got.size(); ++i) ASSERT_EQ(got[i].first, got[i - 1].first + 1) << i;
  const LtcInputStats s = device->stats();
  EXPECT_EQ(s.line.bad_labels, 0);
  EXPECT_EQ(s.line.outliers, 0);
  EXPECT_GT(s.volume_dbfs, -10);
}

using testing::AudioCollector;

// The microphones' PCM with the house LTC on a third input (`mics.channels.ltc`): each period
// carries the line the device fitted to its own LTC, on the stream's sample counter.
TEST(AlsaMicsLtcTest, EachPeriodCarriesTheLineOfItsOwnLtcInput) {
  testing::TempDir dir;
  const FrameRate rate = FrameRate::Parse("30").value();
  const int64_t first = Timecode::Parse("10:00:00:00", rate).value().frames();
  const int frames = 120;
  const double t0 = 1234.25;
  const double spf = 1600 * (1 + 50e-6);  // the generator's clock 50 ppm slow against the interface
  const std::vector<float> ltc = testing::SynthesizeLtc(rate, first, frames, t0, spf);
  auto main_at = [](size_t i) { return 0.25f * static_cast<float>(std::sin(2 * M_PI * 440 * static_cast<double>(i) / 48000)); };
  auto backup_at = [](size_t i) { return 0.125f * static_cast<float>(std::sin(2 * M_PI * 660 * static_cast<double>(i) / 48000)); };
  {
    std::ofstream raw(dir.File("mics.raw"), std::ios::binary);
    auto put = [&](float f) {
      const int32_t v = static_cast<int32_t>(std::lrint(f * 8388607.0));
      const char b[3] = {static_cast<char>(v & 0xFF), static_cast<char>((v >> 8) & 0xFF), static_cast<char>((v >> 16) & 0xFF)};
      raw.write(b, 3);
    };
    for (size_t i = 0; i < ltc.size(); ++i) {
      put(main_at(i));
      put(backup_at(i));
      put(ltc[i]);
    }
    std::ofstream rc(dir.File(".asoundrc"));
    rc << "pcm.duet_mics3 {\n  type file\n  slave.pcm \"null\"\n  file \"/dev/null\"\n  infile \""
       << dir.File("mics.raw") << "\"\n  format \"raw\"\n}\n";
  }
  setenv("HOME", dir.path().c_str(), 1);

  AlsaMicsConfig config;
  config.actor = "A";
  config.pcm.pcm = "duet_mics3";
  config.pcm.channels = 3;
  config.pcm.format = SampleFormat::kS24_3Le;
  config.ltc_channel = 2;
  config.house = rate;
  auto mics = MakeAlsaMicsDevice(config);
  AudioCollector out;
  StreamOutputs outputs;
  outputs.Bind("A/audio", &out);
  ASSERT_TRUE(mics->Start(outputs).ok());
  const int64_t length = static_cast<int64_t>(ltc.size());
  for (int i = 0; i < 300; ++i) {
    const auto b = out.blocks();
    if (!b.empty() && b.back()->first_sample + b.back()->frames() >= length) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  mics->Stop();
  const auto blocks = out.blocks();
  ASSERT_FALSE(blocks.empty());
  // The microphones are channels 0 and 1, not the LTC.
  const CapturedAudio& b0 = *blocks.front();
  ASSERT_EQ(b0.channels, 2);
  const std::vector<int32_t> b0_samples = b0.Int32Samples();
  for (size_t i = 0; i < 100; ++i) {
    const size_t at = static_cast<size_t>(b0.first_sample) + i;
    EXPECT_NEAR(b0_samples[2 * i] / 2147483648.0, main_at(at), 1e-6) << i;
    EXPECT_NEAR(b0_samples[2 * i + 1] / 2147483648.0, backup_at(at), 1e-6) << i;
  }
  // No line before the LTC has been heard; one from a few frames on, that puts every frame's
  // first bit within a sample of where the signal has it.
  EXPECT_FALSE(b0.timecode_line.has_value());
  std::optional<AudioTimecodeLine> line;
  for (const auto& b : blocks) {
    if (b->first_sample + b->frames() < length - 2000) continue;  // the newest, over the most frames
    if (b->timecode_line) line = b->timecode_line;
  }
  ASSERT_TRUE(line.has_value());
  EXPECT_NEAR(line->samples_per_frame, spf, 0.01);
  for (int64_t k : {int64_t{5}, int64_t{60}, int64_t{frames - 2}}) {
    const double fitted = line->sample + static_cast<double>(first + k - line->frame) * line->samples_per_frame;
    EXPECT_NEAR(fitted, t0 + static_cast<double>(k) * spf, 1.0) << "frame " << k;
  }
}

TEST(AlsaLtcTest, AMissingPcmIsAnErrorAtStart) {
  testing::TempDir dir;
  setenv("HOME", dir.path().c_str(), 1);
  PcmConfig pcm;
  pcm.pcm = "duet_no_such_pcm";
  auto device = MakeLtcTimecodeDevice("house-tc", pcm, 0, FrameRate::Parse("30").value());
  Collector out;
  const absl::Status s = device->Start(&out);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find("duet_no_such_pcm"), std::string::npos) << s;
}

TEST(LtcGenTest, WritesAFileOfEveryFrameFromTheStart) {
  testing::TempDir dir;
  const std::string tool = std::string(DUET_BINARY_DIR) + "/daemon/duet_ltc_gen";
  const auto r = testing::Run(tool + " --rate 25 --start 23:59:58:00 --seconds 4 --ppm 40 --out " + dir.File("ltc.wav"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  WavSummary summary;
  auto samples = ReadWavSamples(dir.File("ltc.wav"), &summary);
  ASSERT_TRUE(samples.ok()) << samples.status();
  ASSERT_EQ(samples->size(), 4u * 48000);
  std::vector<float> mono(samples->size());
  for (size_t i = 0; i < mono.size(); ++i) mono[i] = static_cast<float>((*samples)[i] / 2147483648.0);
  LtcDecoder decoder(48000, 25);
  const FrameRate rate = FrameRate::Parse("25").value();
  LtcFrameLine line(48000, rate);
  std::vector<int64_t> frames;
  for (const LtcReading& reading : decoder.Write(mono.data(), mono.size(), 0)) {
    if (auto f = line.Add(reading)) frames.push_back(*f);
  }
  // 100 frames written; the first is dropped at lock, the last needs the next frame's first bit.
  ASSERT_GE(frames.size(), 97u);
  const int64_t start = Timecode::Parse("23:59:58:00", rate).value().frames();
  EXPECT_EQ(frames.front(), start + 1);
  for (size_t i = 1; i < frames.size(); ++i) EXPECT_EQ(frames[i], frames[i - 1] + 1);  // across midnight
  // 40 ppm fast: a frame is 1920 / (1 + 40e-6) samples.
  const double spf = (line.SampleOf(frames.back()).value() - line.SampleOf(frames.front()).value()) /
                     static_cast<double>(frames.back() - frames.front());
  EXPECT_NEAR(spf, 1920 / (1 + 40e-6), 0.01);
  EXPECT_NE(testing::Run(tool + " --rate 31 --out " + dir.File("x.wav")).exit_code, 0);
  EXPECT_NE(testing::Run(tool + " --rate 30").exit_code, 0);  // neither --out nor --pcm
}

TEST(ProbeTest, NeedsNoConfigAndNoHardware) {
  const std::string duetd = std::string(DUET_BINARY_DIR) + "/daemon/duetd";
  const auto json = testing::Run(duetd + " --probe --json");
  ASSERT_EQ(json.exit_code, 0) << json.output;
  const auto doc = nlohmann::json::parse(json.output.substr(json.output.find('{')), nullptr, false);
  ASSERT_FALSE(doc.is_discarded()) << json.output;
  ASSERT_TRUE(doc.contains("devices") && doc["devices"].is_array());
  for (const auto& d : doc["devices"]) EXPECT_TRUE(d.contains("kind") && d.contains("name") && d.contains("config"));
  const auto text = testing::Run(duetd + " --probe");
  EXPECT_EQ(text.exit_code, 0);
  if (doc["devices"].empty()) EXPECT_NE(text.output.find("no sound cards"), std::string::npos) << text.output;
}

TEST(BackendRegistryTest, ConfigBlocksAreValidatedByTheirBackend) {
  BackendRegistry r;
  RegisterHardwareBackends(&r);
  const std::vector<std::string> generic = {"backend", "rate"};
  EXPECT_TRUE(r.Validate(BackendRole::kHouse, "ltc", {{"pcm", "hw:1,0"}, {"channel", 1}}, "house", generic).ok());
  auto unknown = r.Validate(BackendRole::kHouse, "ltc", {{"pcm", "hw:1,0"}, {"drift_ppm", 3}}, "house", generic);
  EXPECT_NE(std::string(unknown.message()).find("house.drift_ppm"), std::string::npos) << unknown;
  auto bad = r.Validate(BackendRole::kHouse, "ltc", {{"pcm", "hw:1,0"}, {"channel", -1}}, "house", generic);
  EXPECT_NE(std::string(bad.message()).find("house.channel"), std::string::npos) << bad;
  auto nopcm = r.Validate(BackendRole::kHouse, "ltc", nlohmann::json::object(), "house", generic);
  EXPECT_NE(std::string(nopcm.message()).find("house.pcm"), std::string::npos) << nopcm;
  EXPECT_FALSE(r.Validate(BackendRole::kHouse, "hid", {{"hid", "12:34"}}, "house", generic).ok());
  EXPECT_TRUE(r.Validate(BackendRole::kHouse, "hid", {{"hid", "1d6b:0104:ABC"}, {"hid_report", {{"id", 2}, {"frames", 7}}}}, "house", generic).ok());
  auto badkey = r.Validate(BackendRole::kHouse, "hid", {{"hid", "1d6b:0104"}, {"hid_report", {{"minute", 2}}}}, "house", generic);
  EXPECT_NE(std::string(badkey.message()).find("house.hid_report.minute"), std::string::npos) << badkey;
  EXPECT_FALSE(r.Validate(BackendRole::kHouse, "mtc", nlohmann::json::object(), "house", generic).ok());
  auto fmt = r.Validate(BackendRole::kMics, "alsa", {{"pcm", "hw:2"}, {"format", "S8"}}, "actors[0].mics", generic);
  EXPECT_NE(std::string(fmt.message()).find("actors[0].mics.format"), std::string::npos) << fmt;
  auto ch = r.Validate(BackendRole::kMics, "alsa", {{"pcm", "hw:2"}, {"channels", {{"main", 0}, {"spare", 1}}}}, "actors[0].mics", generic);
  EXPECT_NE(std::string(ch.message()).find("actors[0].mics.channels.spare"), std::string::npos) << ch;
  auto none = r.Validate(BackendRole::kHouse, "smpte", nlohmann::json::object(), "house", generic);
  EXPECT_NE(std::string(none.message()).find("registered: hid, ltc, mtc"), std::string::npos) << none;
}

}  // namespace
}  // namespace duet
