#include "duet/base/checksum.h"

#include <gtest/gtest.h>

#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>

#include "duet/base/file.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

TEST(ChecksumTest, Crc32MatchesTheCheckValue) {
  const std::string s = "123456789";
  EXPECT_EQ(Crc32Update(0, s.data(), s.size()), 0xCBF43926u);
  // Incremental equals one-shot.
  uint32_t c = Crc32Update(0, s.data(), 4);
  EXPECT_EQ(Crc32Update(c, s.data() + 4, 5), 0xCBF43926u);
}

TEST(ChecksumTest, Sha256MatchesFipsVectors) {
  Sha256 empty;
  EXPECT_EQ(empty.FinishHex(), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  Sha256 abc;
  abc.Update("abc", 3);
  EXPECT_EQ(abc.FinishHex(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  Sha256 split;
  split.Update(two_blocks.data(), 10);
  split.Update(two_blocks.data() + 10, two_blocks.size() - 10);
  EXPECT_EQ(split.FinishHex(), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  Sha256 million;
  const std::string a(1000, 'a');
  for (int i = 0; i < 1000; ++i) million.Update(a.data(), a.size());
  EXPECT_EQ(million.FinishHex(), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

TEST(ChecksumTest, Crc32CombineEqualsTheCrcOfTheConcatenation) {
  const std::string a = "chunk header", b(100000, 'z');
  const uint32_t whole = Crc32Update(Crc32Update(0, a.data(), a.size()), b.data(), b.size());
  EXPECT_EQ(Crc32Combine(Crc32Update(0, a.data(), a.size()), Crc32Update(0, b.data(), b.size()), b.size()), whole);
}

TEST(WritableFileHashTest, HashesAppendsAndGivesUpOnRewrites) {
  testing::TempDir dir;
  auto f = WritableFile::Create(dir.File("a")).value();
  ASSERT_TRUE(f->Append("hello ").ok());
  ASSERT_TRUE(f->AppendV({"wor", "", "ld"}).ok());
  EXPECT_EQ(f->ContentSha256().value(), Sha256File(dir.File("a")).value());
  // A header rewritten in place: the file is no longer what was hashed.
  auto g = WritableFile::Create(dir.File("b")).value();
  ASSERT_TRUE(g->Append("RIFF....data").ok());
  ASSERT_TRUE(g->WriteAt(4, "1234", 4).ok());
  EXPECT_FALSE(g->ContentSha256().has_value());
  // A partial record cut back off leaves the hash valid.
  auto h = WritableFile::Create(dir.File("c")).value();
  ASSERT_TRUE(h->Append("record1").ok());
  ASSERT_TRUE(h->Truncate(7).ok());
  EXPECT_EQ(h->ContentSha256().value(), Sha256File(dir.File("c")).value());
}

// Direct mode: whole blocks with O_DIRECT, the partial one through the page cache; the file is
// exactly what was appended after every append, whatever the sizes, and stays so after a
// truncation and a write in place (which go back to plain writes).
void CheckDirectWrites(const std::string& path) {
  auto f = WritableFile::Create(path, nullptr, /*direct=*/true).value();
  std::string expected;
  std::mt19937 rng(7);
  auto bytes = [&](size_t n) {
    std::string b(n, '\0');
    for (char& c : b) c = static_cast<char>(rng());
    return b;
  };
  for (size_t n : {size_t{1}, size_t{4095}, size_t{1}, size_t{3 << 20}, size_t{12}, size_t{4096}, size_t{1 << 20},
                   size_t{777}, size_t{(1 << 20) + 5}}) {
    const std::string a = bytes(n), b = bytes(n / 3 + 1);
    ASSERT_TRUE(f->AppendV({a, "", b}).ok());
    expected += a + b;
    ASSERT_EQ(f->size(), static_cast<int64_t>(expected.size()));
    // On disk before the next append: what a killed process would leave.
    ASSERT_EQ(ReadFileToString(path).value(), expected) << "after " << n;
    if (n == 12) {
      ASSERT_TRUE(f->Sync().ok());
    }
  }
  ASSERT_TRUE(f->Append(std::string_view("tail")).ok());
  expected += "tail";
  EXPECT_EQ(f->ContentSha256().value(), Sha256File(path).value());
  ASSERT_TRUE(f->Sync().ok());
  ASSERT_TRUE(f->Truncate(5000).ok());
  expected.resize(5000);
  ASSERT_TRUE(f->AppendV({"after", " the cut"}).ok());
  ASSERT_TRUE(f->WriteAt(0, "MCAP", 4).ok());
  expected += "after the cut";
  expected.replace(0, 4, "MCAP");
  f.reset();
  EXPECT_EQ(ReadFileToString(path).value(), expected);
}

TEST(WritableFileDirectTest, WritesExactlyWhatWasAppended) {
  testing::TempDir dir;
  CheckDirectWrites(dir.File("direct.mcap"));
}

TEST(WritableFileDirectTest, AFilesystemWithoutDirectIoGetsPlainWrites) {
  // tmpfs refuses O_DIRECT on older kernels (newer ones take it): either way the same file.
  if (!std::filesystem::is_directory("/dev/shm")) GTEST_SKIP() << "no /dev/shm";
  const std::string dir = "/dev/shm/duet-direct." + std::to_string(::getpid());
  ASSERT_TRUE(std::filesystem::create_directories(dir));
  CheckDirectWrites(dir + "/direct.mcap");
  std::filesystem::remove_all(dir);
}

// A direct-mode file on a real full disk (a 1 MiB tmpfs, which takes O_DIRECT on kernels from 6.6
// on): the kernel's ENOSPC comes back as "disk full", and cutting the file back to the last
// append that succeeded (what the MCAP writer does) leaves exactly those appends, writable again.
TEST(WritableFileDirectTest, AFullDiskFailsTheAppendAndTheCutLeavesWhatSucceeded) {
  const std::string dir = "/tmp/duet-direct-full." + std::to_string(::getpid());
  ASSERT_TRUE(std::filesystem::create_directories(dir));
  if (::geteuid() != 0 || ::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=1m") != 0) {
    std::filesystem::remove_all(dir);
    GTEST_SKIP() << "cannot mount a tmpfs here (not root?)";
  }
  struct Unmount {
    std::string dir;
    ~Unmount() {
      ::umount2(dir.c_str(), MNT_DETACH);
      std::filesystem::remove_all(dir);
    }
  } unmount{dir};
  {
    const std::string path = dir + "/full.mcap";
    auto f = WritableFile::Create(path, nullptr, /*direct=*/true).value();
    std::string expected;
    std::mt19937 rng(11);
    absl::Status failed;
    for (int i = 0; i < 100 && failed.ok(); ++i) {
      std::string piece(10000 + 997 * static_cast<size_t>(i), '\0');
      for (char& c : piece) c = static_cast<char>(rng());
      failed = f->Append(piece);
      if (failed.ok()) expected += piece;
    }
    ASSERT_FALSE(failed.ok()) << "1 MiB never filled";
    EXPECT_EQ(failed.code(), absl::StatusCode::kResourceExhausted) << failed;
    EXPECT_NE(failed.message().find("disk full"), std::string::npos) << failed;
    EXPECT_GT(expected.size(), 512u * 1024) << "failed long before the disk was full";
    ASSERT_TRUE(f->Truncate(static_cast<int64_t>(expected.size())).ok());
    EXPECT_EQ(ReadFileToString(path).value(), expected);
    ASSERT_TRUE(f->Append(std::string_view("end")).ok()) << "the room the failed append took is back";
    expected += "end";
    f.reset();
    EXPECT_EQ(ReadFileToString(path).value(), expected);
  }
}

}  // namespace
}  // namespace duet
