#include "daemon/bundle/bwf.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "duet/base/checksum.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

BwfInfo Info() {
  BwfInfo info;
  info.time_reference = int64_t{3600} * 48000 + 12345;
  info.timecode_rate = FrameRate::Parse("29.97df").value();
  info.scene = "scene<1>";
  info.take = "3";
  info.track_name = "A main";
  return info;
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

TEST(BwfTest, WritesBextTimeReferenceAndIxml) {
  testing::TempDir dir;
  const std::string path = dir.File("a.wav");
  auto w = BwfWriter::Create(path, Info()).value();
  std::vector<int32_t> s(4800);
  for (size_t i = 0; i < s.size(); ++i) s[i] = static_cast<int32_t>(i) << 8;
  ASSERT_TRUE(w->Write(s.data(), 4800).ok());
  ASSERT_TRUE(w->Close().ok());
  auto sum = ReadWavSummary(path).value();
  EXPECT_EQ(sum.frames, 4800);
  EXPECT_EQ(sum.sample_rate, 48000);
  ASSERT_TRUE(sum.has_bext);
  EXPECT_EQ(sum.time_reference, int64_t{3600} * 48000 + 12345);
  EXPECT_NE(sum.ixml.find("<TIMECODE_RATE>30000/1001</TIMECODE_RATE>"), std::string::npos);
  EXPECT_NE(sum.ixml.find("<TIMECODE_FLAG>DF</TIMECODE_FLAG>"), std::string::npos);
  EXPECT_NE(sum.ixml.find("<SCENE>scene&lt;1&gt;</SCENE>"), std::string::npos);
  // Golden bytes: the bext chunk sits before data, TimeReference little-endian at offset 338.
  const std::string bytes = ReadAll(path);
  const size_t bext = bytes.find("bext");
  const size_t data = bytes.find("data");
  ASSERT_NE(bext, std::string::npos);
  ASSERT_LT(bext, data);
  const uint64_t tr = int64_t{3600} * 48000 + 12345;
  std::string le;
  for (int i = 0; i < 8; ++i) le.push_back(static_cast<char>(tr >> (8 * i)));
  EXPECT_EQ(bytes.substr(bext + 8 + 338, 8), le);
  EXPECT_GE(bytes[bext + 8 + 346], 1);  // bext version (libsndfile writes 2)
  auto back = ReadWavSamples(path, nullptr).value();
  EXPECT_EQ(back[1000], 1000 << 8);
}

// A microphone's native depth is what the BWF keeps: 16-bit samples stay 16-bit (2 bytes a
// frame), 32-bit integer and float keep the low bits a 24-bit file would drop, and a crashed
// 16-bit file is repaired on its own block size.
TEST(BwfTest, KeepsTheNativeSampleFormat) {
  testing::TempDir dir;
  struct Case {
    const char* stream_format;
    int bits;
    bool is_float;
    int32_t sample;  // full-scale int32 that survives at that depth
  };
  for (const Case& c : {Case{"s16", 16, false, 0x12340000}, Case{"s24", 24, false, 0x12345600},
                        Case{"s32", 32, false, 0x12345678}, Case{"f32", 32, true, 0x12345600}}) {
    const std::string path = dir.File(std::string(c.stream_format) + ".wav");
    BwfInfo info = Info();
    info.format = ParseStreamSampleFormat(c.stream_format).value();
    auto w = BwfWriter::Create(path, info).value();
    std::vector<int32_t> s(480, c.sample);
    s[1] = -c.sample;
    ASSERT_TRUE(w->Write(s.data(), 480).ok());
    ASSERT_TRUE(w->Close().ok());
    WavSummary sum;
    auto back = ReadWavSamples(path, &sum).value();
    EXPECT_EQ(sum.bits, c.bits) << c.stream_format;
    EXPECT_EQ(sum.float_samples, c.is_float) << c.stream_format;
    ASSERT_EQ(back.size(), 480u);
    EXPECT_EQ(back[0], c.sample) << c.stream_format;
    EXPECT_EQ(back[1], -c.sample) << c.stream_format;
    EXPECT_EQ(sum.has_bext, true);
    // Any reader sees the samples at full scale: a float file holds them in [-1, 1).
    SF_INFO sfi{};
    SNDFILE* sf = sf_open(path.c_str(), SFM_READ, &sfi);
    ASSERT_NE(sf, nullptr);
    sf_command(sf, SFC_SET_NORM_FLOAT, nullptr, SF_FALSE);  // a float file's own values
    float first = 0;
    ASSERT_EQ(sf_readf_float(sf, &first, 1), 1);
    sf_close(sf);
    if (c.is_float) EXPECT_NEAR(first, c.sample / 2147483648.0, 1e-7) << c.stream_format;
  }
  // 16-bit data really is two bytes a sample.
  const auto sixteen = ReadAll(dir.File("s16.wav"));
  const auto twentyfour = ReadAll(dir.File("s24.wav"));
  EXPECT_EQ(twentyfour.size() - sixteen.size(), 480u);
  EXPECT_FALSE(ParseStreamSampleFormat("S24_3LE").ok());
  EXPECT_FALSE(ParseStreamSampleFormat("jpeg").ok());
}

// Issue 30, item 6: WriteRaw puts the device's bytes into the data chunk as they are, in every
// format, and hashes them as it goes: the writer's digest is the read-back WavDataSha256 of the
// file, FindWavData finds exactly those bytes, and a file written through the int32 path has no
// streamed digest (libsndfile converted what it stored).
TEST(BwfTest, RawSamplesAreStoredAsGivenAndHashedAsWritten) {
  testing::TempDir dir;
  for (SampleFormat f : {SampleFormat::kS16Le, SampleFormat::kS24_3Le, SampleFormat::kS32Le, SampleFormat::kFloatLe}) {
    const std::string path = dir.File(std::string(SampleFormatStreamName(f)) + ".wav");
    BwfInfo info = Info();
    info.format = f;
    auto w = BwfWriter::Create(path, info).value();
    std::string bytes;
    for (int i = 0; i < 3 * 480 * static_cast<int>(BytesPerSample(f)); ++i) bytes.push_back(static_cast<char>(i * 37 + 11));
    if (f == SampleFormat::kFloatLe) {  // a float above full scale is kept as it came
      const float loud = 1.5f;
      std::memcpy(bytes.data(), &loud, 4);
    }
    for (int k = 0; k < 3; ++k) {
      const size_t n = 480 * BytesPerSample(f);
      ASSERT_TRUE(w->WriteRaw(reinterpret_cast<const uint8_t*>(bytes.data()) + k * n, 480).ok());
    }
    EXPECT_EQ(w->data_sha256(), std::nullopt) << "before Close";
    ASSERT_TRUE(w->Close().ok());
    EXPECT_EQ(w->frames_written(), 1440);
    const WavData d = FindWavData(path).value();
    EXPECT_EQ(d.bytes, static_cast<int64_t>(bytes.size()));
    EXPECT_EQ(ReadAll(path).substr(static_cast<size_t>(d.offset), bytes.size()), bytes) << SampleFormatStreamName(f);
    ASSERT_TRUE(w->data_sha256().has_value());
    EXPECT_EQ(*w->data_sha256(), WavDataSha256(path).value());
    Sha256 h;
    h.Update(bytes.data(), bytes.size());
    EXPECT_EQ(*w->data_sha256(), h.FinishHex());
    EXPECT_EQ(ReadWavSummary(path).value().frames, 1440);
  }
  auto converted = BwfWriter::Create(dir.File("int32.wav"), Info()).value();
  const std::vector<int32_t> s(480, 0x12345600);
  ASSERT_TRUE(converted->Write(s.data(), 480).ok());
  ASSERT_TRUE(converted->Close().ok());
  EXPECT_EQ(converted->data_sha256(), std::nullopt);
  EXPECT_EQ(FindWavData(dir.File("missing.wav")).status().code(), absl::StatusCode::kNotFound);
}

TEST(BwfTest, RepairRecoversACrashedFile) {
  testing::TempDir dir;
  const std::string path = dir.File("crash.wav");
  {
    auto w = BwfWriter::Create(path, Info()).value();
    std::vector<int32_t> s(48000, 1 << 20);
    ASSERT_TRUE(w->Write(s.data(), 48000).ok());
    ASSERT_TRUE(w->RefreshHeader().ok());
    ASSERT_TRUE(w->Write(s.data(), 24000).ok());
    // Simulate a SIGKILL: the header still says 48000 frames, 72000 are on disk (plus a torn
    // half sample at the end).
    std::ofstream(path, std::ios::binary | std::ios::app) << "x";
    std::filesystem::copy_file(path, dir.File("copy.wav"));
  }
  const std::string crashed = dir.File("copy.wav");
  auto frames = RepairWavHeader(crashed);
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_GE(*frames, 72000);
  auto sum = ReadWavSummary(crashed).value();
  EXPECT_EQ(sum.frames, *frames);
  EXPECT_EQ(sum.time_reference, int64_t{3600} * 48000 + 12345);
}

TEST(BwfTest, FullDiskIsResourceExhausted) {
  testing::TempDir dir;
  auto budget = std::make_shared<WriteBudget>(20000);
  auto w = BwfWriter::Create(dir.File("full.wav"), Info(), budget).value();
  std::vector<int32_t> s(48000, 5);
  absl::Status st = absl::OkStatus();
  for (int i = 0; i < 10 && st.ok(); ++i) {
    st = w->Write(s.data(), 4800);
    if (st.ok()) st = w->RefreshHeader();
  }
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted) << st;
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

// Found by the WAV fuzzer (its input is in the corpus): an iXML chunk whose header claims more
// than the file holds was allocated at the claimed size; now it is damage, said with the sizes.
TEST(BwfTest, AnIxmlChunkClaimingMoreThanTheFileIsDamage) {
  const std::string path = std::string(DUET_SOURCE_DIR) + "/tests/fuzz/corpus/wav/oom-huge-ixml-claim";
  auto s = ReadWavSummary(path);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kDataLoss) << s.status();
  EXPECT_NE(s.status().message().find("iXML chunk claims"), std::string::npos) << s.status();
}

// Found by the WAV fuzzer: a chunk size near 2^32 made the repair's walk step 0 bytes in 32-bit
// arithmetic and never end; now it walks past the end and says there is no data chunk.
TEST(BwfTest, RepairWalksPastAChunkSizeNear4GiB) {
  testing::TempDir dir;
  const std::string src = std::string(DUET_SOURCE_DIR) + "/tests/fuzz/corpus/wav/timeout-chunk-size-wraps";
  const std::string path = dir.File("cut.wav");
  std::filesystem::copy_file(src, path);
  auto r = RepairWavHeader(path);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss) << r.status();
}

}  // namespace
}  // namespace duet
