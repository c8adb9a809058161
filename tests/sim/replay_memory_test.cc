// Replay memory: a one-minute take of the default studio (two rigs at 640x480, 48 kHz
// microphones, 120 Hz mocap) logs about 1.5 GB of device logs; `duetd --replay` reads them a
// chunk at a time, so its peak resident memory (the kernel's VmHWM, which the replay prints)
// stays under a bound far below the logs' size, and the replay still writes the original's files.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/config.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/service_take.h"
#include "tests/support/temp_dir.h"

extern char** environ;

namespace duet {
namespace {

namespace fs = std::filesystem;

// The bound the replay's peak memory must stay under, whatever the take's length.
constexpr int64_t kPeakBoundBytes = 500LL << 20;

struct Child {
  int status = -1;
  std::string output;
};

// Runs `argv` with its stdout in a file and returns its exit status and what it printed.
Child RunChild(const std::vector<std::string>& argv, const std::string& out_path) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  Child c;
  pid_t pid = -1;
  const int err = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (err != 0) return c;
  if (::waitpid(pid, &c.status, 0) != pid) return c;
  c.output = ReadFileToString(out_path).value_or("");
  return c;
}

int64_t BytesUnder(const fs::path& dir) {
  int64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) n += static_cast<int64_t>(e.file_size());
  }
  return n;
}

TEST(ReplayMemoryTest, AOneMinuteTakeReplaysInBoundedMemory) {
  testing::TempDir original, replayed;
  auto config = ParseStudioConfig(R"({"device_log": true})");
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = original.path();
  std::optional<TakeInfo> take;
  {
    auto studio = BuildStudio(*config, SystemClock::Get());
    ASSERT_TRUE(studio.ok()) << studio.status();
    ASSERT_TRUE((*studio)->Start().ok());
    ASSERT_TRUE((*studio)->WaitForLock(5000).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    auto done = testing::RecordServiceTake(studio->get(), 60, "long");
    (*studio)->Shutdown();
    ASSERT_TRUE(done.ok()) << done.status();
    take = *done;
  }
  ASSERT_EQ(take->state, TakeState::kComplete) << take->failure;
  const int64_t log_bytes = BytesUnder(fs::path(take->path) / "devicelog");
  // Held whole, these logs alone would be several times the bound.
  ASSERT_GT(log_bytes, 2 * kPeakBoundBytes) << "the one-minute take logged only " << log_bytes << " bytes";

  const Child c = RunChild({std::string(DUET_BINARY_DIR) + "/daemon/duetd", "--replay", take->path, "--root", replayed.path()},
                           original.path() + "/replay_stdout.txt");
  ASSERT_TRUE(WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0) << "duetd --replay: status " << c.status << "\n" << c.output;
  // The child's own VmHWM: getrusage() would count what this process had resident when it forked.
  double peak_mb = -1;
  const size_t at = c.output.find("peak memory ");
  ASSERT_NE(at, std::string::npos) << c.output;
  ASSERT_EQ(std::sscanf(c.output.c_str() + at, "peak memory %lf MB", &peak_mb), 1) << c.output;
  std::printf("device logs %.0f MB; %s", log_bytes / 1e6, c.output.c_str());
  EXPECT_GT(peak_mb, 0);
  EXPECT_LT(peak_mb * 1e6, static_cast<double>(kPeakBoundBytes)) << "bound " << kPeakBoundBytes / 1e6 << " MB";

  const fs::path again = fs::path(replayed.path()) / take->id;
  ASSERT_TRUE(fs::exists(again / "take.json")) << c.output;
  EXPECT_EQ(testing::ReplayDigest(again.string()).value_or("no digest"), testing::ReplayDigest(take->path).value());
}

}  // namespace
}  // namespace duet
