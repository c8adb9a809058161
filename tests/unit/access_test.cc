// Tokens and roles (daemon/core/access.h) and the paths that come from outside
// (daemon/core/paths.h): what is refused, and that nothing outside the root is reached.

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "daemon/core/access.h"
#include "daemon/core/paths.h"
#include "duet/base/file.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

mode_t ModeOf(const std::string& path) {
  struct stat st {};
  EXPECT_EQ(::stat(path.c_str(), &st), 0);
  return st.st_mode & 0777;
}

TEST(AccessTest, ATokenFileGrantsEachTokenItsRoleAndNoMore) {
  testing::TempDir dir;
  const std::string file = dir.path() + "/tokens";
  auto observer = MakeToken(Role::kObserver, "wall-screen");
  auto op = MakeToken(Role::kOperator, "");
  auto admin = MakeToken(Role::kAdmin, "it@studio");
  ASSERT_TRUE(observer.ok() && op.ok() && admin.ok());
  EXPECT_TRUE(observer->token.starts_with("duet_"));
  EXPECT_EQ(observer->token.size(), 5u + 43u);  // 256 bits, base64url without padding
  EXPECT_NE(observer->token, op->token);
  for (const NewToken* t : {&*observer, &*op, &*admin}) ASSERT_TRUE(AppendTokenLine(file, t->line).ok());
  EXPECT_EQ(ModeOf(file), 0600u);
  // Only hashes are kept: no token appears in the file.
  const std::string text = ReadFileToString(file).value();
  EXPECT_EQ(text.find(observer->token), std::string::npos);
  EXPECT_EQ(text.find(admin->token.substr(5)), std::string::npos);

  auto policy = AccessPolicy::FromTokenFile(file);
  ASSERT_TRUE(policy.ok()) << policy.status();
  EXPECT_FALSE((*policy)->open());
  auto as = [&](const NewToken& t, Role needed) { return (*policy)->Authorize("Bearer " + t.token, needed, "it"); };
  auto seen = as(*observer, Role::kObserver);
  ASSERT_TRUE(seen.ok()) << seen.status();
  EXPECT_EQ(seen->who, "wall-screen");
  EXPECT_EQ(seen->role, Role::kObserver);
  EXPECT_EQ(as(*observer, Role::kOperator).status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_NE(as(*observer, Role::kOperator).status().message().find("needs operator"), std::string::npos);
  EXPECT_TRUE(as(*op, Role::kOperator).ok());
  EXPECT_TRUE(as(*op, Role::kObserver).ok());
  EXPECT_EQ(as(*op, Role::kAdmin).status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_TRUE(as(*op, Role::kOperator)->who.starts_with("operator-"));
  EXPECT_TRUE(as(*admin, Role::kAdmin).ok());

  for (const std::string& bad : {std::string(""), std::string("Bearer "), std::string("Basic abc"),
                                 "Bearer " + op->token + "x", "bearer " + op->token, std::string("Bearer duet_nope")}) {
    EXPECT_EQ((*policy)->Authorize(bad, Role::kObserver, "it").status().code(), absl::StatusCode::kUnauthenticated) << bad;
  }
}

TEST(AccessTest, ANewTokenWorksWithoutARestartAndABrokenFileKeepsTheOldOnes) {
  testing::TempDir dir;
  const std::string file = dir.path() + "/tokens";
  auto first = MakeToken(Role::kOperator, "a");
  ASSERT_TRUE(AppendTokenLine(file, first->line).ok());
  auto policy = AccessPolicy::FromTokenFile(file);
  ASSERT_TRUE(policy.ok());
  auto second = MakeToken(Role::kObserver, "b");
  EXPECT_EQ((*policy)->Authorize("Bearer " + second->token, Role::kObserver, "it").status().code(),
            absl::StatusCode::kUnauthenticated);
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // re-read at most once a second
  ASSERT_TRUE(AppendTokenLine(file, second->line).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  EXPECT_TRUE((*policy)->Authorize("Bearer " + second->token, Role::kObserver, "it").ok());
  // A line someone broke by hand: the tokens read before stay in force.
  std::ofstream(file, std::ios::app) << "not a token line\n";
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  EXPECT_TRUE((*policy)->Authorize("Bearer " + first->token, Role::kOperator, "it").ok());
}

TEST(AccessTest, MalformedTokenFilesAndOpenFilesAreRefused) {
  testing::TempDir dir;
  const std::string file = dir.path() + "/tokens";
  EXPECT_EQ(AccessPolicy::FromTokenFile(file).status().code(), absl::StatusCode::kNotFound);
  const std::string hash(64, 'a');
  for (const std::string& line : {std::string("xyz operator"), hash + " root", hash, hash + " operator a b",
                                  std::string(63, 'a') + " operator", std::string(64, 'G') + " admin"}) {
    std::ofstream(file, std::ios::trunc) << "# comment\n\n" << line << "\n";
    auto p = AccessPolicy::FromTokenFile(file);
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << line;
    EXPECT_NE(p.status().message().find("line 3"), std::string::npos) << p.status();
  }
  std::ofstream(file, std::ios::trunc) << hash << " admin  # the IT desk\n";
  EXPECT_TRUE(AccessPolicy::FromTokenFile(file).ok());
  // A token file others can read is not appended to.
  ::chmod(file.c_str(), 0644);
  EXPECT_EQ(AppendTokenLine(file, hash + " admin").code(), absl::StatusCode::kPermissionDenied);
  EXPECT_FALSE(ParseRole("root").ok());
  EXPECT_FALSE(MakeToken(Role::kAdmin, "has space").ok());
  // Without a token file anyone is the local admin.
  AccessPolicy open;
  EXPECT_TRUE(open.open());
  EXPECT_EQ(open.Authorize("", Role::kAdmin, "it")->who, "local");
}

TEST(PathsTest, TakePathsResolveInsideTheRootOnly) {
  testing::TempDir dir;
  const std::string root = dir.path() + "/takes";
  fs::create_directories(root + "/2026-12-17/scene_001");
  fs::create_directories(dir.path() + "/elsewhere/x_001");
  EXPECT_EQ(ResolveInsideRoot(root, "2026-12-17/scene_001").value(), root + "/2026-12-17/scene_001");
  EXPECT_EQ(ResolveInsideRoot(root, root + "/2026-12-17/scene_001").value(), root + "/2026-12-17/scene_001");
  EXPECT_EQ(ResolveInsideRoot(root, root + "/./2026-12-17//scene_001/").value(), root + "/2026-12-17/scene_001");
  for (const std::string& bad : {dir.path() + "/elsewhere/x_001", std::string("/etc"), root, root + "/..",
                                 root + "/2026-12-17/../../elsewhere/x_001", std::string("../elsewhere/x_001"),
                                 std::string("2026-12-17/../../elsewhere"), std::string("")}) {
    EXPECT_EQ(ResolveInsideRoot(root, bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  // A take folder that is a symlink out of the root is not followed, by id or by path.
  fs::create_directory_symlink(dir.path() + "/elsewhere/x_001", root + "/2026-12-17/linked_001");
  EXPECT_EQ(ResolveInsideRoot(root, "2026-12-17/linked_001").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ResolveInsideRoot(root, root + "/2026-12-17/linked_001").status().code(), absl::StatusCode::kInvalidArgument);
  // The root itself may be a symlink (a take disk mounted elsewhere).
  fs::create_directory_symlink(root, dir.path() + "/root-link");
  EXPECT_TRUE(ResolveInsideRoot(dir.path() + "/root-link", "2026-12-17/scene_001").ok());
}

TEST(PathsTest, BundleFilesAreRegularFilesInsideTheBundle) {
  testing::TempDir dir;
  fs::create_directories(dir.path() + "/A");
  std::ofstream(dir.path() + "/A/main.wav") << "x";
  EXPECT_EQ(BundleFile(dir.path(), "A/main.wav").value(), dir.path() + "/A/main.wav");
  EXPECT_EQ(BundleFile(dir.path(), "A/none.wav").status().code(), absl::StatusCode::kNotFound);
  for (const char* bad : {"../../etc/passwd", "/dev/zero", "/etc/hostname", "A/../../x", "./A/main.wav", "A//main.wav", ""}) {
    EXPECT_EQ(BundleFile(dir.path(), bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  fs::create_symlink("/etc/hostname", dir.path() + "/A/link.wav");
  EXPECT_EQ(BundleFile(dir.path(), "A/link.wav").status().code(), absl::StatusCode::kInvalidArgument);
  fs::create_directory_symlink("/etc", dir.path() + "/etcdir");
  EXPECT_EQ(BundleFile(dir.path(), "etcdir/hostname").status().code(), absl::StatusCode::kInvalidArgument);
  ASSERT_EQ(::mkfifo((dir.path() + "/A/fifo").c_str(), 0600), 0);
  EXPECT_EQ(BundleFile(dir.path(), "A/fifo").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(BundleFile(dir.path(), "A").status().code(), absl::StatusCode::kInvalidArgument);
}

// Bundle files are created with O_NOFOLLOW: a symlink where one goes is an error, and what it
// points to is untouched.
TEST(PathsTest, BundleFilesNeverFollowASymlinkOut) {
  testing::TempDir dir;
  const std::string target = dir.path() + "/outside.txt";
  std::ofstream(target) << "keep";
  fs::create_symlink(target, dir.path() + "/color.mcap");
  EXPECT_FALSE(WritableFile::Create(dir.path() + "/color.mcap").ok());
  EXPECT_FALSE(WritableFile::OpenExisting(dir.path() + "/color.mcap").ok());
  fs::create_symlink(target, dir.path() + "/take.json.tmp");
  EXPECT_FALSE(WriteFileAtomically(dir.path() + "/take.json", "{}").ok());
  EXPECT_EQ(ReadFileToString(target).value(), "keep");
}

}  // namespace
}  // namespace duet
