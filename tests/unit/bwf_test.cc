#include "daemon/bundle/bwf.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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
