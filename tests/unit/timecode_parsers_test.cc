// MTC, HID and LTC decoding on golden input; the LTC line's fitted frame boundaries against the
// encoder's truth.

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <vector>

#include "duet/drivers/timecode_parsers.h"
#include "tests/support/ltc_signal.h"

namespace duet {
namespace {

// Quarter-frame bytes F1 0nnndddd for `fields` at `rate_bits` (0 = 24, 1 = 25, 2 = 29.97 DF, 3 = 30).
std::vector<uint8_t> QuarterFrames(int h, int m, int s, int f, int rate_bits) {
  const int nib[8] = {f & 0xF, f >> 4, s & 0xF, s >> 4, m & 0xF, m >> 4, h & 0xF, (h >> 4) | (rate_bits << 1)};
  std::vector<uint8_t> out;
  for (int p = 0; p < 8; ++p) {
    out.push_back(0xF1);
    out.push_back(static_cast<uint8_t>((p << 4) | nib[p]));
  }
  return out;
}

TEST(MtcParserTest, AssemblesQuarterFramesOverTwoFrames) {
  MtcParser p;
  const auto bytes = QuarterFrames(1, 2, 3, 4, 3);  // 01:02:03:04 at 30
  std::vector<MtcReading> got;
  // One message per read, 1/120 s apart (a quarter frame at 30 fps), as rawmidi delivers them.
  for (size_t i = 0; i < bytes.size(); i += 2) {
    auto r = p.Feed(&bytes[i], 2, static_cast<MonoNs>(i / 2) * 8'333'333);
    got.insert(got.end(), r.begin(), r.end());
  }
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].fields, (TimecodeFields{1, 2, 3, 4, false}));
  EXPECT_EQ(got[0].rate, MtcRate::k30);
  EXPECT_EQ(got[0].arrival_ns, 0);  // piece 0 started the frame
  EXPECT_EQ(got[1].fields, (TimecodeFields{1, 2, 3, 5, false}));
  EXPECT_EQ(got[1].arrival_ns, 4 * 8'333'333);  // piece 4 started the next
  EXPECT_FALSE(got[0].full_frame);
  EXPECT_EQ(p.stats().quarter_frames, 8);
  EXPECT_EQ(p.stats().out_of_order, 0);
}

TEST(MtcParserTest, DropFrameRateAndRealtimeBytesInterleaved) {
  MtcParser p;
  auto bytes = QuarterFrames(0, 1, 0, 2, 2);  // 00:01:00;02 at 29.97 DF
  bytes.insert(bytes.begin() + 3, 0xF8);     // a MIDI clock inside a message
  bytes.insert(bytes.begin() + 7, 0xFE);     // active sensing
  auto got = p.Feed(bytes.data(), bytes.size(), 0, /*spread_bytes=*/true);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].fields, (TimecodeFields{0, 1, 0, 2, true}));
  EXPECT_EQ(got[0].rate, MtcRate::k2997Df);
  EXPECT_EQ(HouseFrameOf(got[0].fields, MtcFrameRate(got[0].rate)).value(), 1800);
  EXPECT_EQ(got[1].fields, (TimecodeFields{0, 1, 0, 3, true}));
  // Byte timing at MIDI's 320 us per byte: piece 0's data byte is byte 1.
  EXPECT_EQ(got[0].arrival_ns, 320'000);
}

TEST(MtcParserTest, OutOfOrderPiecesRestartTheSet) {
  MtcParser p;
  auto bytes = QuarterFrames(10, 20, 30, 10, 1);  // 25 fps
  // Swap pieces 2 and 3 (one lost and re-sent late, say).
  std::swap(bytes[4], bytes[6]);
  std::swap(bytes[5], bytes[7]);
  auto got = p.Feed(bytes.data(), bytes.size(), 0);
  EXPECT_TRUE(got.empty());
  EXPECT_GE(p.stats().out_of_order, 2);
  // The next complete set in order decodes.
  const auto good = QuarterFrames(10, 20, 30, 12, 1);
  got = p.Feed(good.data(), good.size(), 1000);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].fields, (TimecodeFields{10, 20, 30, 12, false}));
  EXPECT_EQ(got[0].rate, MtcRate::k25);
}

TEST(MtcParserTest, ReverseRunningSetsAreFlagged) {
  MtcParser p;
  const auto fwd = QuarterFrames(2, 0, 0, 6, 3);
  std::vector<uint8_t> rev;
  for (int piece = 7; piece >= 0; --piece) {
    rev.push_back(0xF1);
    rev.push_back(fwd[static_cast<size_t>(piece) * 2 + 1]);
  }
  auto got = p.Feed(rev.data(), rev.size(), 0);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(got[0].reverse);
  EXPECT_EQ(got[0].fields, (TimecodeFields{2, 0, 0, 6, false}));
}

TEST(MtcParserTest, FullFrameSysExIsAJump) {
  MtcParser p;
  // F0 7F 7F 01 01 hh mm ss ff F7; hh bits 5-6 = 3 (30 fps), 23:59:59:29.
  const std::vector<uint8_t> full = {0xF0, 0x7F, 0x7F, 0x01, 0x01, 0x60 | 23, 59, 59, 29, 0xF7};
  auto got = p.Feed(full.data(), full.size(), 77);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(got[0].full_frame);
  EXPECT_EQ(got[0].fields, (TimecodeFields{23, 59, 59, 29, false}));
  EXPECT_EQ(got[0].arrival_ns, 77);
  EXPECT_EQ(p.stats().full_frames, 1);
  // Too short, out of range, and cut short by a status byte: malformed, nothing decoded.
  const std::vector<uint8_t> bad = {0xF0, 0x7F, 0x7F, 0x01, 0x01, 0x60, 0x00, 0xF7,
                                    0xF0, 0x7F, 0x7F, 0x01, 0x01, 0x60 | 24, 0, 0, 0, 0xF7,
                                    0xF0, 0x7F, 0x7F, 0x01, 0x90, 0x40, 0x7F};
  got = p.Feed(bad.data(), bad.size(), 0);
  EXPECT_TRUE(got.empty());
  EXPECT_EQ(p.stats().malformed, 3);
  // Other SysEx (an identity reply) is not timecode and not an error.
  const std::vector<uint8_t> other = {0xF0, 0x7E, 0x00, 0x06, 0x02, 0x41, 0xF7};
  EXPECT_TRUE(p.Feed(other.data(), other.size(), 0).empty());
  EXPECT_EQ(p.stats().malformed, 3);
}

TEST(MtcParserTest, InconsistentQuarterFrameFieldsAreMalformed) {
  MtcParser p;
  const auto bytes = QuarterFrames(1, 2, 3, 31, 3);  // frame 31 at 30 fps
  EXPECT_TRUE(p.Feed(bytes.data(), bytes.size(), 0).empty());
  EXPECT_EQ(p.stats().malformed, 1);
}

TEST(HidTimecodeTest, ParsesTheConfiguredLayout) {
  HidReportLayout layout;  // id 1, h m s f flags at 1..5
  layout.report_id = 1;
  HidStats stats;
  const uint8_t report[] = {1, 13, 37, 59, 29, 0x03, 0xAA};
  auto r = ParseHidTimecodeReport(layout, report, sizeof report, &stats);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->fields, (TimecodeFields{13, 37, 59, 29, true}));
  EXPECT_TRUE(r->generator_locked);
  HidReportLayout other{0, 3, 2, 1, 0, 4};  // unnumbered, reversed order
  const uint8_t report2[] = {0x00, 7, 6, 5};
  EXPECT_FALSE(ParseHidTimecodeReport(other, report2, sizeof report2, &stats).ok());  // short
  const uint8_t report3[] = {7, 6, 5, 4, 0x00};
  r = ParseHidTimecodeReport(other, report3, sizeof report3, &stats);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->fields, (TimecodeFields{4, 5, 6, 7, false}));
}

TEST(HidTimecodeTest, ShortWrongIdAndOutOfRangeReportsAreCounted) {
  HidReportLayout layout;
  layout.report_id = 2;
  HidStats stats;
  const uint8_t short_report[] = {2, 1, 2};
  const uint8_t wrong_id[] = {3, 1, 2, 3, 4, 0};
  const uint8_t bad_hours[] = {2, 24, 0, 0, 0, 0};
  auto a = ParseHidTimecodeReport(layout, short_report, sizeof short_report, &stats);
  auto b = ParseHidTimecodeReport(layout, wrong_id, sizeof wrong_id, &stats);
  auto c = ParseHidTimecodeReport(layout, bad_hours, sizeof bad_hours, &stats);
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(a.status().message()).find("3 bytes"), std::string::npos);
  EXPECT_FALSE(b.ok());
  EXPECT_FALSE(c.ok());
  EXPECT_EQ(stats.reports, 3);
  EXPECT_EQ(stats.wrong_length, 1);
  EXPECT_EQ(stats.wrong_id, 1);
  EXPECT_EQ(stats.malformed, 1);
}

TEST(TimecodeFieldsTest, DropFrameFlagMustMatchTheHouseRate) {
  const FrameRate df = FrameRate::Parse("29.97df").value();
  const FrameRate ndf = FrameRate::Parse("29.97ndf").value();
  EXPECT_EQ(HouseFrameOf({0, 10, 0, 0, true}, df).value(), 17982);
  EXPECT_FALSE(HouseFrameOf({0, 10, 0, 0, false}, df).ok());
  EXPECT_FALSE(HouseFrameOf({0, 10, 0, 0, true}, ndf).ok());
  EXPECT_FALSE(HouseFrameOf({0, 1, 0, 0, true}, df).ok());  // a label DF skips
}

// LTC at a generator clock `ppm` off the interface, decoded by libltc, fitted by the line.
struct LtcCase {
  const char* rate;
  const char* start;   // first label
  int frames;
  double ppm;
};

class LtcRoundTripTest : public ::testing::TestWithParam<LtcCase> {};

TEST_P(LtcRoundTripTest, EveryFrameDecodedAndEveryBoundaryWithinOneSample) {
  const LtcCase c = GetParam();
  const FrameRate rate = FrameRate::Parse(c.rate).value();
  const int sr = 48000;
  // The generator's clock runs `ppm` fast: its frames are shorter in the interface's samples.
  const double gen_sr = sr / (1 + c.ppm * 1e-6);
  const double spf = gen_sr * static_cast<double>(rate.den()) / static_cast<double>(rate.num());
  const int64_t first = Timecode::Parse(c.start, rate).value().frames();
  // Truth: the generator's frame k starts at lead + k * spf, a real-valued sample position.
  const double lead = 1000.25;
  std::vector<float> audio = testing::SynthesizeLtc(rate, first, c.frames + 1, lead, spf);
  audio.resize(audio.size() + 2000, 0.0f);
  auto boundary = [&](int64_t k) { return lead + static_cast<double>(k) * spf; };

  LtcDecoder dec(sr, rate.fps());
  LtcFrameLine line(sr, rate);
  std::vector<LtcReading> readings;
  std::vector<std::optional<int64_t>> frames;
  // Periods of 480 samples with running positions, as the capture thread feeds it.
  for (size_t pos = 0; pos < audio.size(); pos += 480) {
    const size_t n = std::min<size_t>(480, audio.size() - pos);
    for (const LtcReading& r : dec.Write(audio.data() + pos, n, static_cast<int64_t>(pos))) {
      readings.push_back(r);
      frames.push_back(line.Add(r));
    }
  }
  // Every frame but the last (a decoder sees a frame end at the next frame's first transition).
  ASSERT_GE(readings.size(), static_cast<size_t>(c.frames - 1));
  const int64_t day = rate.frames_per_day();
  double worst_raw = 0, worst_fit = 0;
  for (size_t i = 0; i < readings.size(); ++i) {
    // Every decoded label is the frame the encoder wrote at that place.
    const int64_t k = std::llround((static_cast<double>(readings[i].first_sample) - lead) / spf);
    const Timecode truth = Timecode::FromFrames((first + k) % day, rate).value();
    EXPECT_EQ(readings[i].fields, FieldsOf(truth)) << "reading " << i;
    const double truth_sample = boundary(k);
    worst_raw = std::max(worst_raw, std::abs(readings[i].first_sample - truth_sample));
    if (i == 0) {
      EXPECT_FALSE(frames[i].has_value());  // the first frame after lock is dropped
      continue;
    }
    ASSERT_TRUE(frames[i].has_value()) << "reading " << i << " " << readings[i].fields.ToString();
    EXPECT_EQ(*frames[i], first + k);  // unwrapped across midnight
  }
  double mean_signed = 0;
  for (int k = 1; k < c.frames - 1; ++k) {
    const double fitted = line.SampleOf(first + k).value();
    worst_fit = std::max(worst_fit, std::abs(fitted - boundary(k)));
    mean_signed += (fitted - boundary(k)) / (c.frames - 2);
  }

  // On the first bits' edges (LtcReading::first_edge) the line is within a hundredth of a
  // sample here (0.01, 0.002, 0.003, 0.008, 0.0006); on libltc's whole-sample first_sample it
  // was half a sample off, early or late by the rate.
  EXPECT_LE(worst_fit, 0.05) << "raw first_sample off by up to " << worst_raw << " samples";
  EXPECT_LE(std::abs(mean_signed), 0.02);
  std::cout << c.rate << " at " << c.ppm << " ppm: libltc's first_sample within " << worst_raw
            << " samples of truth, the fitted boundaries within " << worst_fit << " (mean "
            << mean_signed << ")\n";
  RecordProperty("worst_raw_samples", std::to_string(worst_raw));
  RecordProperty("worst_fit_samples", std::to_string(worst_fit));
  EXPECT_EQ(line.stats().outliers, 0);
  EXPECT_EQ(line.stats().discontinuities, 0);
}

INSTANTIATE_TEST_SUITE_P(
    Rates, LtcRoundTripTest,
    ::testing::Values(LtcCase{"30", "23:59:50:00", 600, 50},       // across midnight
                      LtcCase{"25", "10:00:59:00", 500, -50},      // a minute boundary
                      LtcCase{"24", "00:59:58:00", 480, 50},       // an hour boundary
                      LtcCase{"29.97df", "00:00:59;00", 600, 50},  // 00:01:00;02 follows ;29
                      LtcCase{"29.97df", "23:59:50;00", 600, -50}),
    [](const auto& info) {
      std::string n = std::string(info.param.rate) + "_" + std::to_string(info.index);
      for (char& ch : n) if (ch == '.') ch = '_';
      return n;
    });

// LTC on channel 2 of three interleaved 32-bit channels (two microphones of noise-free tone
// beside it), with a half-second pause: every frame is read off its own channel, and the loss is
// reported once, ten frames into the pause, and again after the signal came back and paused.
TEST(LtcChannelDecoderTest, ReadsItsChannelAndReportsEachPauseOnce) {
  const FrameRate rate = FrameRate::Parse("25").value();
  const int sr = 48000;
  const double spf = sr / 25.0;
  std::vector<float> ltc = testing::SynthesizeLtc(rate, 90000, 50, 100.0, spf);  // 2 s
  const size_t pause = sr / 2;
  std::vector<float> signal = ltc;
  signal.insert(signal.end(), pause, 0.0f);
  signal.insert(signal.end(), ltc.begin(), ltc.end());  // the same frames again: only loss matters here
  signal.insert(signal.end(), pause, 0.0f);
  const int channels = 3;
  std::vector<int32_t> interleaved(signal.size() * channels);
  for (size_t i = 0; i < signal.size(); ++i) {
    const double tone = std::sin(static_cast<double>(i) * 0.05);
    interleaved[i * channels + 0] = static_cast<int32_t>(tone * 1e9);
    interleaved[i * channels + 1] = static_cast<int32_t>(-tone * 1e9);
    interleaved[i * channels + 2] = static_cast<int32_t>(signal[i] * 2e9);
  }
  LtcChannelDecoder dec(sr, rate.fps(), 2);
  std::vector<LtcReading> readings;
  std::vector<int64_t> lost_at;
  for (size_t pos = 0; pos < signal.size(); pos += 480) {
    const int64_t n = static_cast<int64_t>(std::min<size_t>(480, signal.size() - pos));
    const LtcChannelDecoder::Period p =
        dec.Feed(interleaved.data() + pos * channels, n, channels, static_cast<int64_t>(pos));
    readings.insert(readings.end(), p.readings.begin(), p.readings.end());
    if (p.lost) lost_at.push_back(static_cast<int64_t>(pos) + n);
  }
  ASSERT_GE(readings.size(), 2u * 48);
  for (const LtcReading& r : readings) {
    const int64_t k = std::llround((static_cast<double>(r.first_sample % static_cast<int64_t>(ltc.size() + pause)) - 100.0) / spf);
    EXPECT_EQ(r.fields, FieldsOf(Timecode::FromFrames(90000 + k, rate).value())) << r.first_sample;
  }
  // Each loss is reported in the first period that ends more than ten frames after the last bit
  // heard before it.
  ASSERT_EQ(lost_at.size(), 2u);
  const int64_t ten_frames = static_cast<int64_t>(10 * spf);
  for (const int64_t at : lost_at) {
    int64_t heard_until = -1;
    for (const LtcReading& r : readings) {
      if (r.last_sample < at) heard_until = std::max(heard_until, r.last_sample);
    }
    EXPECT_GT(at - heard_until, ten_frames);
    EXPECT_LE(at - heard_until, ten_frames + 480);
  }
  EXPECT_LT(lost_at[0], static_cast<int64_t>(ltc.size() + pause));  // inside the first pause
  // A channel the capture does not have reads nothing.
  LtcChannelDecoder missing(sr, rate.fps(), 5);
  EXPECT_TRUE(missing.Feed(interleaved.data(), 480, channels, 0).readings.empty());
}

TEST(LtcFrameLineTest, OneBadFrameNeverBendsTheLineAndAJumpIsCounted) {
  const FrameRate rate = FrameRate::Parse("30").value();
  LtcFrameLine line(48000, rate);
  auto reading = [](int64_t frame, int64_t sample) {
    LtcReading r;
    r.fields = FieldsOf(Timecode::FromFrames(frame, FrameRate::Parse("30").value()).value());
    r.first_sample = sample;
    return r;
  };
  for (int64_t k = 0; k < 100; ++k) line.Add(reading(1000 + k, k * 1600 + ((k * 7) % 11) - 5));
  const double before = line.SampleOf(1200).value();
  // A spoofed frame far off, and one that claims the wrong label at the right place.
  EXPECT_FALSE(line.Add(reading(5000, 100 * 1600)).has_value());
  EXPECT_FALSE(line.Add(reading(1105, 101 * 1600)).has_value());
  EXPECT_TRUE(line.Add(reading(1102, 102 * 1600)).has_value());
  EXPECT_NEAR(line.SampleOf(1200).value(), before, 0.5);
  EXPECT_EQ(line.stats().outliers, 2);
  // The generator is re-jammed to 02:00:00:00: after five agreeing frames the line follows.
  const int64_t jam = Timecode::Parse("02:00:00:00", rate).value().frames();
  for (int64_t k = 0; k < 6; ++k) line.Add(reading(jam + k, (103 + k) * 1600));
  EXPECT_EQ(line.stats().discontinuities, 1);
  EXPECT_NEAR(line.SampleOf(jam + 10).value(), 113 * 1600, 1.0);
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

// Four 480-sample periods at 48 kHz timed by read times late by 300, 50, 400 and 200 us: a frame
// boundary inside the last one is timed by the on-time one (50 us late), carried at the nominal
// rate; a fifth period pushes the oldest out.
TEST(RecentPeriodTimesTest, TimesASampleByTheEarliestOfTheLastPeriods) {
  constexpr double kNs = 1e9 / 48000;
  RecentPeriodTimes t(48000, 4);
  EXPECT_FALSE(t.TimeOf(0).has_value());
  const int64_t base = 5'000'000'000;
  auto truth = [&](double sample) { return base + sample * kNs; };
  const int64_t late_us[] = {300, 50, 400, 200};
  for (int i = 0; i < 4; ++i) t.Add(480 * i, static_cast<int64_t>(truth(480 * i)) + late_us[i] * 1000);
  EXPECT_NEAR(static_cast<double>(*t.TimeOf(1700.5)), truth(1700.5) + 50e3, 1.0);
  EXPECT_NEAR(static_cast<double>(*t.TimeOf(100)), truth(100) + 50e3, 1.0);  // before the newest period too
  t.Add(1920, static_cast<int64_t>(truth(1920)) + 350'000);
  t.Add(2400, static_cast<int64_t>(truth(2400)) + 350'000);  // the 50 us period is now gone
  EXPECT_NEAR(static_cast<double>(*t.TimeOf(2500)), truth(2500) + 200e3, 1.0);
  t.Reset();
  EXPECT_FALSE(t.TimeOf(2500).has_value());
}

}  // namespace
}  // namespace duet
