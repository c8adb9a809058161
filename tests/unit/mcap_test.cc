#include "daemon/bundle/mcap.h"
#include "daemon/bundle/mcap_reader.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "duet/base/checksum.h"
#include "tests/support/temp_dir.h"

namespace duet::mcap {
namespace {

std::string Le(uint64_t v, int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s.push_back(static_cast<char>(v >> (8 * i)));
  return s;
}
std::string Str(const std::string& s) { return Le(s.size(), 4) + s; }
std::string Rec(uint8_t op, const std::string& body) {
  return std::string(1, static_cast<char>(op)) + Le(body.size(), 8) + body;
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

std::string WriteSmall(const std::string& path, int messages, uint64_t chunk_size) {
  auto w = Writer::Open(WritableFile::Create(path).value(), {"duet", "duet-test", chunk_size}).value();
  const uint16_t sc = w->AddSchema("test.Msg", "protobuf", "SCHEMA").value();
  const uint16_t ch = w->AddChannel(sc, "/a", "protobuf", {{"actor", "A"}}).value();
  for (int i = 0; i < messages; ++i) {
    EXPECT_TRUE(w->Write(ch, static_cast<uint32_t>(i), 1000 + i, 2000 + i, "payload" + std::to_string(i)).ok());
  }
  EXPECT_TRUE(w->Close().ok());
  return ReadAll(path);
}

// The leading bytes are assembled here by hand from the specification's record layouts.
TEST(McapTest, GoldenLeadingRecords) {
  testing::TempDir dir;
  const std::string bytes = WriteSmall(dir.File("a.mcap"), 1, 1 << 20);
  std::string expected("\x89MCAP0\r\n", 8);
  expected += Rec(0x01, Str("duet") + Str("duet-test"));
  expected += Rec(0x03, Le(1, 2) + Str("test.Msg") + Str("protobuf") + Str("SCHEMA"));
  const std::string meta = Str("actor") + Str("A");
  expected += Rec(0x04, Le(1, 2) + Le(1, 2) + Str("/a") + Str("protobuf") + Str(meta));
  const std::string msg = Rec(0x05, Le(1, 2) + Le(0, 4) + Le(1000, 8) + Le(2000, 8) + "payload0");
  const std::string chunk_body = Le(1000, 8) + Le(1000, 8) + Le(msg.size(), 8) +
                                 Le(Crc32Update(0, msg.data(), msg.size()), 4) + Str("") +
                                 Le(msg.size(), 8) + msg;
  expected += Rec(0x06, chunk_body);
  expected += Rec(0x07, Le(1, 2) + Le(16, 4) + Le(1000, 8) + Le(0, 8));
  const uint32_t data_crc = Crc32Update(0, expected.data(), expected.size());
  expected += Rec(0x0F, Le(data_crc, 4));
  ASSERT_GE(bytes.size(), expected.size());
  EXPECT_EQ(bytes.substr(0, expected.size()), expected);
  EXPECT_EQ(bytes.substr(bytes.size() - 8), std::string("\x89MCAP0\r\n", 8));
}

TEST(McapTest, ScanReadsBackEveryMessageAndChecksTheSummary) {
  testing::TempDir dir;
  const std::string bytes = WriteSmall(dir.File("a.mcap"), 500, 2000);
  auto scan = Scan(bytes);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_TRUE(scan->has_footer);
  EXPECT_TRUE(scan->summary_present);
  EXPECT_TRUE(scan->tail_problem.empty()) << scan->tail_problem;
  EXPECT_EQ(scan->summary_message_count, 500u);
  EXPECT_GT(scan->chunk_count, 10u);
  ASSERT_EQ(scan->messages.size(), 500u);
  EXPECT_EQ(scan->messages[499].sequence, 499u);
  EXPECT_EQ(scan->messages[499].data, "payload499");
  EXPECT_EQ(scan->channels.at(1).metadata.at("actor"), "A");
}

TEST(McapTest, CorruptChunkIsDetected) {
  testing::TempDir dir;
  std::string bytes = WriteSmall(dir.File("a.mcap"), 50, 1 << 20);
  const size_t at = bytes.find("payload17");
  ASSERT_NE(at, std::string::npos);
  bytes[at] = 'X';
  auto scan = Scan(bytes);
  // The chunk CRC catches it; the data-section CRC then makes the closed file fail loudly.
  EXPECT_FALSE(scan.ok() && scan->tail_problem.empty());
}

TEST(McapTest, EveryTruncationScansAndRebuildKeepsCompleteChunks) {
  testing::TempDir dir;
  const std::string full = WriteSmall(dir.File("full.mcap"), 60, 300);
  size_t last_count = 0;
  for (size_t cut = 8 + 9 + 8 + 4 + 9; cut < full.size(); cut += 37) {
    auto scan = Scan(std::string_view(full).substr(0, cut));
    ASSERT_TRUE(scan.ok()) << cut << ": " << scan.status();
    EXPECT_GE(scan->messages.size(), last_count);
    last_count = scan->messages.size();
  }
  // A crash mid-file, then recovery.
  const std::string cut_path = dir.File("cut.mcap");
  { std::ofstream(cut_path, std::ios::binary) << full.substr(0, full.size() / 2); }
  const size_t before = Scan(std::string_view(full).substr(0, full.size() / 2))->messages.size();
  auto kept = RebuildMcap(cut_path);
  ASSERT_TRUE(kept.ok()) << kept.status();
  EXPECT_EQ(*kept, before);
  EXPECT_GT(before, 10u);
  auto rescanned = Scan(ReadAll(cut_path));
  ASSERT_TRUE(rescanned.ok());
  EXPECT_TRUE(rescanned->has_footer);
  EXPECT_EQ(rescanned->summary_message_count, before);
}

TEST(McapTest, AFullDiskLeavesAFileThatClosesOnceThereIsRoom) {
  testing::TempDir dir;
  const std::string path = dir.File("full.mcap");
  auto budget = std::make_shared<WriteBudget>(3000);
  auto w = Writer::Open(WritableFile::Create(path, budget).value(), {"", "duet", 500}).value();
  const uint16_t sc = w->AddSchema("test.Msg", "protobuf", "S").value();
  const uint16_t ch = w->AddChannel(sc, "/a", "protobuf").value();
  int accepted = 0;
  absl::Status st;
  for (int i = 0; i < 1000 && st.ok(); ++i) {
    st = w->Write(ch, static_cast<uint32_t>(i), i, i, std::string(100, 'x'));
    ++accepted;  // the message is buffered even when flushing its chunk failed
  }
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted);
  // Still a valid prefix: every record on disk is whole.
  auto partial = Scan(ReadAll(path));
  ASSERT_TRUE(partial.ok());
  EXPECT_FALSE(partial->has_footer);
  EXPECT_NE(partial->tail_problem.find("data end"), std::string::npos) << partial->tail_problem;
  budget->Grant(1 << 20);  // the take's reserve is released
  ASSERT_TRUE(w->Close().ok());
  auto closed = Scan(ReadAll(path));
  ASSERT_TRUE(closed.ok()) << closed.status();
  EXPECT_TRUE(closed->has_footer);
  EXPECT_EQ(closed->messages.size(), static_cast<size_t>(accepted));
  EXPECT_EQ(closed->summary_message_count, static_cast<uint64_t>(accepted));
}

TEST(McapTest, NotMcapIsDataLoss) {
  EXPECT_EQ(Scan("hello world, not mcap").status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace duet::mcap

namespace duet::mcap {
namespace {

// Depth-like payloads: smooth 16-bit ramps that compress well, and noise that does not.
std::string Payload(int i, bool noisy) {
  std::string p(4096, '\0');
  uint32_t x = 2463534242u + static_cast<uint32_t>(i);
  for (size_t k = 0; k < p.size(); k += 2) {
    x ^= x << 13, x ^= x >> 17, x ^= x << 5;
    const uint16_t v = noisy ? static_cast<uint16_t>(x) : static_cast<uint16_t>(1500 + (k / 2 + i) % 1000);
    p[k] = static_cast<char>(v & 0xff);
    p[k + 1] = static_cast<char>(v >> 8);
  }
  return p;
}

class McapCompressionTest : public ::testing::TestWithParam<Compression> {
 protected:
  // A writer of `path` in the test's codec, chunks closed at `chunk_size` bytes.
  std::unique_ptr<Writer> OpenWriter(const std::string& path, uint64_t chunk_size) const {
    WriterOptions o{"duet", "duet-test", chunk_size};
    o.compression = GetParam();
    return Writer::Open(WritableFile::Create(path).value(), o).value();
  }
};

TEST_P(McapCompressionTest, RoundTripsEveryMessageWithItsCrcChecked) {
  testing::TempDir dir;
  const std::string path = dir.File("c.mcap");
  auto w = OpenWriter(path, 64 << 10);
  const uint16_t sc = w->AddSchema("test.Msg", "protobuf", "SCHEMA").value();
  const uint16_t ch = w->AddChannel(sc, "/depth", "protobuf").value();
  for (int i = 0; i < 300; ++i) {
    // Header and payload as two parts, as the recorder writes them.
    const std::string head = "head" + std::to_string(i);
    ASSERT_TRUE(w->WriteParts(ch, static_cast<uint32_t>(i), 1000 + i, 2000 + i, {head, Payload(i, i % 7 == 0)}).ok());
  }
  ASSERT_TRUE(w->Close().ok());
  // The hash kept while writing is the file's.
  ASSERT_TRUE(w->sha256().has_value());
  EXPECT_EQ(*w->sha256(), Sha256File(path).value());
  const std::string bytes = ReadAll(path);
  auto scan = Scan(bytes);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_TRUE(scan->tail_problem.empty()) << scan->tail_problem;
  ASSERT_EQ(scan->messages.size(), 300u);
  for (int i = 0; i < 300; ++i) {
    EXPECT_EQ(scan->messages[static_cast<size_t>(i)].data, "head" + std::to_string(i) + Payload(i, i % 7 == 0)) << i;
  }
  if (GetParam() == Compression::kNone) {
    EXPECT_EQ(scan->compressed_chunks, 0u);
    EXPECT_EQ(w->stored_bytes(), w->records_bytes());
  } else {
    EXPECT_EQ(scan->compressed_chunks, scan->chunk_count);
    EXPECT_LT(w->stored_bytes(), w->records_bytes() / 2);
    // The chunk records name their codec as the specification spells it.
    EXPECT_NE(bytes.find(Str(CompressionRecordName(GetParam()))), std::string::npos);
  }
}

TEST_P(McapCompressionTest, ACorruptCompressedChunkIsCaught) {
  if (GetParam() == Compression::kNone) GTEST_SKIP() << "covered by CorruptChunkIsDetected";
  testing::TempDir dir;
  const std::string path = dir.File("c.mcap");
  auto w = OpenWriter(path, 1 << 20);
  const uint16_t ch = w->AddChannel(w->AddSchema("m", "protobuf", "S").value(), "/d", "protobuf").value();
  for (int i = 0; i < 50; ++i) ASSERT_TRUE(w->Write(ch, static_cast<uint32_t>(i), i, i, Payload(i, false)).ok());
  ASSERT_TRUE(w->Close().ok());
  std::string bytes = ReadAll(path);
  // Flip a byte in the middle of the compressed records.
  const size_t chunk = bytes.find(Str(CompressionRecordName(GetParam())));
  ASSERT_NE(chunk, std::string::npos);
  bytes[chunk + 200] = static_cast<char>(bytes[chunk + 200] ^ 0x5a);
  auto scan = Scan(bytes);
  EXPECT_FALSE(scan.ok() && scan->tail_problem.empty());
}

// The chunk-at-a-time reader finds every message Scan() finds, with the same times, sequences,
// channels and bytes (read back through ReadChunk), in every codec.
TEST_P(McapCompressionTest, TheChunkedReaderReadsWhatScanReads) {
  testing::TempDir dir;
  const std::string path = dir.File("c.mcap");
  auto w = OpenWriter(path, 16 << 10);
  const uint16_t sc = w->AddSchema("test.Msg", "protobuf", "SCHEMA").value();
  const uint16_t a = w->AddChannel(sc, "/a", "protobuf", {{"seam", "a"}}).value();
  const uint16_t b = w->AddChannel(sc, "/b", "protobuf", {{"seam", "b"}}).value();
  for (int i = 0; i < 200; ++i) {
    ASSERT_TRUE(w->Write(i % 3 == 0 ? b : a, static_cast<uint32_t>(i / 2), 5000 - i, 0, Payload(i, i % 5 == 0)).ok());
  }
  ASSERT_TRUE(w->Close().ok());
  const std::string bytes = ReadAll(path);
  auto scan = Scan(bytes);
  ASSERT_TRUE(scan.ok()) << scan.status();
  auto reader = ChunkedReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_TRUE((*reader)->tail_problem().empty()) << (*reader)->tail_problem();
  EXPECT_EQ((*reader)->chunk_count(), scan->chunk_count);
  EXPECT_GT((*reader)->chunk_count(), 3u);
  EXPECT_EQ((*reader)->channels().at(b).metadata.at("seam"), "b");
  EXPECT_EQ((*reader)->schemas().at(sc).name, "test.Msg");
  const auto& refs = (*reader)->messages();
  ASSERT_EQ(refs.size(), scan->messages.size());
  for (size_t i = 0; i < refs.size(); ++i) {
    const Message& want = scan->messages[i];
    EXPECT_EQ(refs[i].log_time, want.log_time) << i;
    EXPECT_EQ(refs[i].sequence, want.sequence) << i;
    EXPECT_EQ(refs[i].channel_id, want.channel_id) << i;
    auto chunk = (*reader)->ReadChunk(refs[i].chunk);
    ASSERT_TRUE(chunk.ok()) << chunk.status();
    EXPECT_EQ(std::string_view(**chunk).substr(refs[i].offset, refs[i].size), want.data) << i;
  }
}

// Cut short anywhere, the reader keeps the messages of the complete chunks before the cut, as
// Scan() does, and says why it stopped.
TEST(McapChunkedReaderTest, AFileCutShortReadsUpToItsLastCompleteChunk) {
  testing::TempDir dir;
  const std::string full = WriteSmall(dir.File("full.mcap"), 60, 200);
  for (size_t cut : {full.size() / 4, full.size() / 2, full.size() - 40}) {
    const std::string path = dir.File("cut.mcap");
    {
      std::ofstream f(path, std::ios::binary | std::ios::trunc);
      f.write(full.data(), static_cast<std::streamsize>(cut));
    }
    auto scan = Scan(full.substr(0, cut));
    ASSERT_TRUE(scan.ok()) << scan.status();
    auto reader = ChunkedReader::Open(path);
    ASSERT_TRUE(reader.ok()) << reader.status();
    EXPECT_EQ((*reader)->messages().size(), scan->messages.size()) << "cut at " << cut;
    EXPECT_GT((*reader)->messages().size(), 0u);
    if (scan->messages.size() < 60) EXPECT_FALSE((*reader)->tail_problem().empty()) << "cut at " << cut;
  }
  const std::string path = dir.File("junk.mcap");
  std::ofstream(path, std::ios::binary) << "not an mcap file at all";
  EXPECT_EQ(ChunkedReader::Open(path).status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(ChunkedReader::Open(dir.File("missing.mcap")).status().code(), absl::StatusCode::kNotFound);
}

INSTANTIATE_TEST_SUITE_P(Codecs, McapCompressionTest,
                         ::testing::Values(Compression::kNone, Compression::kZstd, Compression::kLz4),
                         [](const auto& param_info) { return std::string(CompressionConfigName(param_info.param)); });

TEST(McapCompressionNames, ParseTheConfigNames) {
  EXPECT_EQ(ParseCompression("zstd").value(), Compression::kZstd);
  EXPECT_EQ(ParseCompression("lz4").value(), Compression::kLz4);
  EXPECT_EQ(ParseCompression("none").value(), Compression::kNone);
  EXPECT_EQ(ParseCompression("gzip").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace duet::mcap
