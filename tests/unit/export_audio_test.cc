// The export's pieces read and written a block at a time (issue 30, item 6: a take's exports in
// constant memory): the block reader gives ReadWavSamples' values, the block writer WriteWav's
// bytes, and the conformer the same samples however its input is cut, equal to libsoxr's
// one-shot resampling of the whole.

#include <soxr.h>

#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "daemon/bundle/bwf.h"
#include "daemon/core/finalize.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

std::vector<int32_t> Noise(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 0.2);
  std::vector<int32_t> out(n);
  // A tone under noise, at 24 bits (what the export keeps).
  for (size_t i = 0; i < n; ++i) {
    const double v = 0.3 * std::sin(static_cast<double>(i) * 0.031) + g(rng);
    out[i] = static_cast<int32_t>(std::clamp(v, -0.99, 0.99) * 8388607.0) * 256;
  }
  return out;
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

TEST(ExportAudioTest, TheConformerDoesNotDependOnHowItsInputIsCut) {
  const std::vector<int32_t> in = Noise(240'020, 3);  // 5 s of a +85 ppm device
  const int64_t out_count = 240'000;
  // libsoxr's one-shot resampling of the whole, with the same specification.
  std::vector<int32_t> oneshot(static_cast<size_t>(out_count) + 64, 0);
  const soxr_io_spec_t io = soxr_io_spec(SOXR_INT32_I, SOXR_INT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_VHQ, 0);
  size_t idone = 0, odone = 0;
  ASSERT_EQ(soxr_oneshot(static_cast<double>(in.size()), static_cast<double>(out_count), 1, in.data(), in.size(), &idone,
                         oneshot.data(), oneshot.size(), &odone, &io, &q, nullptr),
            nullptr);
  oneshot.resize(static_cast<size_t>(out_count));
  ASSERT_GT(odone, static_cast<size_t>(out_count) - 64);

  const std::vector<int32_t> whole = ConformAudio(in, out_count).value();
  ASSERT_EQ(whole.size(), static_cast<size_t>(out_count));
  EXPECT_EQ(whole, oneshot);
  for (size_t block : {size_t{1}, size_t{480}, size_t{4097}, size_t{65536}}) {
    auto c = AudioConformer::Create(static_cast<int64_t>(in.size()), out_count).value();
    std::vector<int32_t> out;
    for (size_t at = 0; at < in.size(); at += block) {
      ASSERT_TRUE(c->Push(in.data() + at, std::min(block, in.size() - at), &out).ok());
    }
    ASSERT_TRUE(c->Finish(&out).ok());
    EXPECT_EQ(out, oneshot) << "blocks of " << block;
  }
  // Nothing in: silence of the length asked.
  EXPECT_EQ(ConformAudio({}, 100).value(), std::vector<int32_t>(100, 0));
}

TEST(ExportAudioTest, BlockReadsAndWritesAreTheWholeFilesReadsAndWrites) {
  testing::TempDir dir;
  const std::vector<int32_t> samples = Noise(100'003, 5);
  ASSERT_TRUE(WriteWav(dir.File("whole.wav"), 48000, 1, samples, nullptr).ok());
  auto w = WavWriter::Create(dir.File("blocks.wav"), 48000, 1, nullptr).value();
  for (size_t at = 0; at < samples.size(); at += 7000) {
    ASSERT_TRUE(w->Write(samples.data() + at, static_cast<int64_t>(std::min<size_t>(7000, samples.size() - at))).ok());
  }
  ASSERT_TRUE(w->Close().ok());
  EXPECT_EQ(ReadAll(dir.File("blocks.wav")), ReadAll(dir.File("whole.wav")));

  const std::vector<int32_t> whole = ReadWavSamples(dir.File("whole.wav"), nullptr).value();
  EXPECT_EQ(whole, samples);
  auto r = WavReader::Open(dir.File("blocks.wav")).value();
  EXPECT_EQ(r->frames(), static_cast<int64_t>(samples.size()));
  std::vector<int32_t> read, block(6553);
  for (;;) {
    const int64_t got = r->Read(block.data(), static_cast<int64_t>(block.size())).value();
    if (got == 0) break;
    read.insert(read.end(), block.begin(), block.begin() + got);
  }
  EXPECT_EQ(read, whole);
  EXPECT_EQ(WavReader::Open(dir.File("missing.wav")).status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace duet
