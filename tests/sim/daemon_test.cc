// The real duetd and duetctl binaries on the simulated studio: console errors, SIGTERM, SIGKILL
// and recovery, a full disk.

#include <gtest/gtest.h>
#include <sys/mount.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "nlohmann/json.hpp"
#include "sim/burnin.h"
#include "tests/support/daemon_fixture.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;
using testing::Child;


using testing::kDuetctl;
using testing::kDuetd;

class DaemonTest : public testing::DaemonFixture {};

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST_F(DaemonTest, ConsoleFailsWithOneLineReasons) {
  auto unreachable = Ctl("status");
  EXPECT_EQ(unreachable.exit_code, 3);
  EXPECT_NE(unreachable.output.find("cannot reach duetd"), std::string::npos) << unreachable.output;
  EXPECT_EQ(Lines(unreachable.output), 1);

  auto daemon = StartDaemon();
  // Global flags after the subcommand as well as before it.
  auto json_after = Ctl("status --json");
  EXPECT_EQ(json_after.exit_code, 0) << json_after.output;
  EXPECT_NE(json_after.output.find("LOCK_STATE_LOCKED"), std::string::npos) << json_after.output;
  auto not_armed = Ctl("take start");
  EXPECT_EQ(not_armed.exit_code, 1);
  EXPECT_NE(not_armed.output.find("no take is armed"), std::string::npos) << not_armed.output;
  auto unsafe = Ctl("take arm --slate ../x");
  EXPECT_EQ(unsafe.exit_code, 1);
  EXPECT_EQ(Lines(unsafe.output), 1);
  EXPECT_FALSE(fs::exists(dir_.File("x")));
  ASSERT_EQ(Ctl("take arm --slate s1").exit_code, 0);
  auto bad_tc = Ctl("take start --at 25:61:00:00");
  EXPECT_EQ(bad_tc.exit_code, 1);
  EXPECT_NE(bad_tc.output.find("25:61:00:00"), std::string::npos) << bad_tc.output;
  EXPECT_EQ(Lines(bad_tc.output), 1);
  EXPECT_EQ(Ctl("take stop --after 1").exit_code, 1);  // armed, not recording
  EXPECT_EQ(Ctl("take abort").exit_code, 0);
  EXPECT_EQ(Ctl("take nonsense").exit_code, 2);
}

// The console's ready-to-roll commands against the real daemon: `ready`, `take start
// --when-ready` printing each device's first frame, and a repeated --request-id.
TEST_F(DaemonTest, ConsoleRollsWhenReadyAndRepeatsAreAnswered) {
  auto daemon = StartDaemon();
  // Fits settle within a second or two; on a loaded machine the mocap's arrival jitter may keep
  // it degraded (not ready) for longer, which `ready` must then say.
  auto ready = Ctl("ready");
  for (int i = 0; i < 150 && ready.exit_code != 0; ++i) {
    EXPECT_EQ(ready.exit_code, 1) << ready.output;
    EXPECT_NE(ready.output.find("NOT READY"), std::string::npos) << ready.output;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ready = Ctl("ready");
  }
  ASSERT_EQ(ready.exit_code, 0) << ready.output;
  EXPECT_NE(ready.output.find("A/rig"), std::string::npos) << ready.output;
  EXPECT_NE(ready.output.find("ready to roll"), std::string::npos) << ready.output;
  auto arm = Ctl("take arm --slate roll --request-id job-1");
  ASSERT_EQ(arm.exit_code, 0) << arm.output;
  auto arm_again = Ctl("take arm --slate roll --request-id job-1");
  ASSERT_EQ(arm_again.exit_code, 0) << arm_again.output;
  EXPECT_EQ(arm_again.output, arm.output);
  auto start = Ctl("take start --when-ready --ready-timeout 30 --lead-ms 300 --request-id job-2");
  ASSERT_EQ(start.exit_code, 0) << start.output;
  for (const char* device : {"A/rig", "A/mics", "A/face", "B/rig", "B/mics", "B/face", "mocap"}) {
    EXPECT_NE(start.output.find(std::string("first      ") + device), std::string::npos) << start.output;
  }
  EXPECT_NE(start.output.find("on the start frame"), std::string::npos) << start.output;
  EXPECT_EQ(Ctl("take start --request-id job-2").output, start.output);
  // The start answers once every device's first frame is known (up to the device timeout and a
  // second past the start frame): a stop 5 s in is still ahead of every writer. A stop a writer
  // has already passed would be refused (SimStopTest).
  auto stop = Ctl("take stop --after 5 --request-id job-3");
  ASSERT_EQ(stop.exit_code, 0) << stop.output;
  auto m = ReadManifest(OnlyTakeDir());
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->state, "complete");
  EXPECT_EQ(m->device_starts.size(), 7u);  // each actor's rig, mics and face, and the mocap
}

// `duetctl monitor` on a pipe: plain text (no escapes), 80 columns, every microphone with its
// level and the live one marked, the house timecode, the take and each device.
TEST_F(DaemonTest, ConsoleMonitorDrawsMetersTimecodeTakeAndDevices) {
  auto daemon = StartDaemon();
  ASSERT_EQ(Ctl("take arm --slate watched").exit_code, 0);
  ASSERT_EQ(Ctl("take start --no-wait").exit_code, 0);
  auto view = Ctl("monitor --refreshes 3");
  ASSERT_EQ(view.exit_code, 0) << view.output;
  EXPECT_EQ(view.output.find('\033'), std::string::npos) << "escape codes on a pipe";
  for (const char* want : {"house ", "LOCKED", "watched_001", "RECORDING", "A  main", "A  backup", "B  main",
                           "B  backup", " dB", "LIVE", "A/rig", "mocap", "missed 0 meter updates"}) {
    EXPECT_NE(view.output.find(want), std::string::npos) << want << "\n" << view.output;
  }
  size_t widest = 0, from = 0;
  for (size_t nl; (nl = view.output.find('\n', from)) != std::string::npos; from = nl + 1) widest = std::max(widest, nl - from);
  EXPECT_LE(widest, 80u) << view.output;
  // `listen` streams raw 16 kHz s16le until its reader goes away (head takes 1 s of it).
  auto heard = testing::Run(kDuetctl + " --server " + Addr() + " listen --actor A | head -c 32000 | wc -c");
  EXPECT_EQ(heard.exit_code, 0) << heard.output;
  EXPECT_NE(heard.output.find("32000"), std::string::npos) << heard.output;
  auto unknown = Ctl("listen --actor Z");
  EXPECT_EQ(unknown.exit_code, 1) << unknown.output;
  EXPECT_NE(unknown.output.find("unknown actor \"Z\""), std::string::npos) << unknown.output;
  // `snapshot` saves the face preview whole: a JPEG of at most 320 pixels across, and says what
  // frame it is.
  auto snap = Ctl("snapshot --actor B --out " + dir_.File("face.jpg"));
  ASSERT_EQ(snap.exit_code, 0) << snap.output;
  EXPECT_NE(snap.output.find("actor B color frame"), std::string::npos) << snap.output;
  {
    std::ifstream jpeg(dir_.File("face.jpg"), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(jpeg)), std::istreambuf_iterator<char>());
    int w = 0, h = 0;
    auto luma = sim::DecodeJpegToGrey(bytes, &w, &h);
    ASSERT_TRUE(luma.ok()) << luma.status();
    EXPECT_EQ(w, 320);
    EXPECT_EQ(h, 240);
  }
  auto depth = Ctl("--json snapshot --actor A --depth --out " + dir_.File("depth.jpg"));
  ASSERT_EQ(depth.exit_code, 0) << depth.output;
  EXPECT_NE(depth.output.find("\"legend_max_mm\""), std::string::npos) << depth.output;
  EXPECT_FALSE(std::filesystem::exists(dir_.File("depth.jpg.part")));
  auto nobody = Ctl("snapshot --actor Z --out " + dir_.File("z.jpg"));
  EXPECT_EQ(nobody.exit_code, 1) << nobody.output;
  auto only_a = Ctl("monitor --actor A --refreshes 2");
  EXPECT_EQ(only_a.output.find("B  main"), std::string::npos) << only_a.output;
  EXPECT_EQ(Ctl("take abort").exit_code, 0);
}

// What duetd refuses at start, each in one line and exit status 1, before it opens a device.
TEST_F(DaemonTest, ARefusedListenOrABadConfigEndsDuetdAtOnceInOneLine) {
  const std::string port = std::to_string(port_);
  auto lan = testing::Run(kDuetd + " --listen 0.0.0.0:" + port + " --root " + root_);
  EXPECT_EQ(lan.exit_code, 1) << lan.output;
  EXPECT_EQ(Lines(lan.output), 1) << lan.output;
  EXPECT_NE(lan.output.find("refusing to listen"), std::string::npos) << lan.output;
  EXPECT_NE(lan.output.find("auth.tokens"), std::string::npos) << lan.output;
  // Tokens but no TLS: refused unless told --insecure.
  const std::string tokens = dir_.File("tokens");
  auto made = testing::Run(kDuetctl + " token new --role operator --name op --file " + tokens);
  ASSERT_EQ(made.exit_code, 0) << made.output;
  const std::string config = dir_.File("duetd.json");
  std::ofstream(config) << R"({"auth": {"tokens": ")" << tokens << R"("}})";
  auto plain = testing::Run(kDuetd + " --config " + config + " --listen 0.0.0.0:" + port + " --root " + root_);
  EXPECT_EQ(plain.exit_code, 1) << plain.output;
  EXPECT_EQ(Lines(plain.output), 1) << plain.output;
  EXPECT_NE(plain.output.find("--insecure"), std::string::npos) << plain.output;
  auto fox = testing::Run(kDuetd + " --foxglove 0.0.0.0:0 --root " + root_ + " --listen " + Addr());
  EXPECT_EQ(fox.exit_code, 1) << fox.output;
  EXPECT_NE(fox.output.find("Foxglove"), std::string::npos) << fox.output;
  // Bad configs: a rate dividing by zero, a token file that is not there, TLS half given.
  for (const std::string& bad : {std::string(R"({"mocap": {"rate": "60/0"}})"),
                                 std::string(R"({"auth": {"tokens": "/nonexistent/tokens"}})"),
                                 std::string(R"({"tls": {"cert": "/etc/hostname"}})")}) {
    std::ofstream(config, std::ios::trunc) << bad;
    auto r = testing::Run(kDuetd + " --config " + config + " --listen " + Addr() + " --root " + root_);
    EXPECT_EQ(r.exit_code, 1) << bad << ": " << r.output;
    EXPECT_EQ(Lines(r.output), 1) << bad << ": " << r.output;
  }
  EXPECT_FALSE(fs::exists(root_));  // no take root made: nothing was started
}

// A loopback duetd with tokens: duetctl sends its token from --token-file or DUET_TOKEN.
TEST_F(DaemonTest, ALoopbackDaemonWithTokensAsksDuetctlForOne) {
  const std::string tokens = dir_.File("tokens");
  auto made = testing::Run(kDuetctl + " token new --role observer --name screen --file " + tokens);
  ASSERT_EQ(made.exit_code, 0) << made.output;
  const std::string observer = made.output.substr(made.output.rfind('\n', made.output.size() - 2) + 1);
  const std::string token_file = dir_.File("observer.token");
  std::ofstream(token_file) << observer;
  const std::string config = dir_.File("duetd.json");
  std::ofstream(config) << R"({"auth": {"tokens": ")" << tokens << R"("}})";
  Child daemon({kDuetd, "--config", config, "--listen", Addr(), "--root", root_}, dir_.File("duetd.log"));
  testing::RunResult st;
  for (int i = 0; i < 150; ++i) {
    st = Ctl("--token-file " + token_file + " --json status");
    if (st.output.find("LOCK_STATE_LOCKED") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_NE(st.output.find("LOCK_STATE_LOCKED"), std::string::npos) << st.output << Log();
  auto none = Ctl("status");
  EXPECT_EQ(none.exit_code, 1) << none.output;
  EXPECT_NE(none.output.find("token"), std::string::npos) << none.output;
  auto env = testing::Run("DUET_TOKEN=" + observer.substr(0, observer.size() - 1) + " " + kDuetctl + " --server " + Addr() +
                          " take arm --slate x");
  EXPECT_EQ(env.exit_code, 1) << env.output;
  EXPECT_NE(env.output.find("needs operator"), std::string::npos) << env.output;
  EXPECT_NE(Log().find("refused ArmTake"), std::string::npos) << Log();
  daemon.Terminate();
}

TEST_F(DaemonTest, SigtermFinishesTheTakeAndExitsZero) {
  auto daemon = StartDaemon();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ASSERT_EQ(Ctl("take arm --slate term").exit_code, 0);
  ASSERT_EQ(Ctl("take start --lead-ms 200").exit_code, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  daemon->Signal(SIGTERM);
  EXPECT_EQ(daemon->Wait(), 0) << Log();
  auto m = ReadManifest(OnlyTakeDir());
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->state, "complete");
  EXPECT_GT(m->stop_frame, m->start_frame);
  auto report = VerifyBundle(OnlyTakeDir()).value();
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]) << "\n"
                         << ReadFileToString(OnlyTakeDir() + "/take.json").value_or("") << Log();
}

TEST_F(DaemonTest, SigkillMidTakeIsRecoveredOnRestart) {
  {
    auto daemon = StartDaemon();
    std::this_thread::sleep_for(std::chrono::seconds(2));
    ASSERT_EQ(Ctl("take arm --slate crash --device-log").exit_code, 0);
    ASSERT_EQ(Ctl("take start --lead-ms 200").exit_code, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(3200));
    daemon->Signal(SIGKILL);
    EXPECT_EQ(daemon->Wait(), 128 + SIGKILL);
  }
  const std::string dir = OnlyTakeDir();
  const TakeManifest before = ReadManifest(dir).value();
  ASSERT_EQ(before.state, "recording");
  std::map<std::string, int64_t> listed;  // what the last periodic manifest had seen written
  for (const StreamRecord& s : before.streams) listed[s.name] = s.count;
  auto daemon = StartDaemon();
  auto m = ReadManifest(dir).value();
  EXPECT_EQ(m.state, "recovered");
  EXPECT_TRUE(m.recovered);
  EXPECT_FALSE(m.recovery_notes.empty());
  EXPECT_FALSE(fs::exists(dir + "/.reserve"));
  for (const StreamRecord& s : m.streams) {
    const std::string path = dir + "/" + s.file;
    if (s.kind == "audio") {
      auto w = ReadWavSummary(path);
      ASSERT_TRUE(w.ok()) << s.name;
      EXPECT_EQ(w->frames, s.count);
    } else {
      auto map = MappedFile::Open(path).value();
      auto scan = mcap::Scan(map.view()).value();
      EXPECT_TRUE(scan.has_footer) << s.name;
      EXPECT_EQ(static_cast<int64_t>(scan.messages.size()), s.count);
    }
    // Everything the daemon had reported written before it died is still there. (How much is
    // lost at most is a benchmark figure: it depends on the machine keeping up.)
    EXPECT_GT(s.count, 0) << s.name;
    EXPECT_GE(s.count, listed[s.name]) << s.name;
  }
  // The device logs, cut short by the kill, are closed and listed, the console's commands in them.
  std::set<std::string> logged;
  for (const DeviceLogRecord& d : m.device_logs) {
    logged.insert(d.device_id);
    auto map = MappedFile::Open(dir + "/" + d.file).value();
    auto scan = mcap::Scan(map.view()).value();
    EXPECT_TRUE(scan.has_footer) << d.file;
    EXPECT_EQ(static_cast<int64_t>(scan.messages.size()), d.messages) << d.file;
    EXPECT_GT(d.messages, 0) << d.file;
  }
  EXPECT_EQ(logged, (std::set<std::string>{"console", "house-tc", "A/rig", "A/mics", "A/face", "B/rig", "B/mics",
                                           "B/face", "mocap"}));
  for (const DeviceLogRecord& d : m.device_logs) {
    if (d.device_id == "console") EXPECT_EQ(d.seams.at("commands"), 2) << "arm and start";
  }
  auto takes = Ctl("takes");
  EXPECT_NE(takes.output.find("recovered"), std::string::npos) << takes.output;
  auto verify = Ctl("take verify " + dir);
  EXPECT_EQ(verify.exit_code, 0) << verify.output;
}

class FullDiskTest : public DaemonTest, public ::testing::WithParamInterface<bool> {};

TEST_P(FullDiskTest, FailsTheTakeLoudlyAndLeavesAValidPartialBundle) {
  // A small tmpfs (real ENOSPC, needs root), or the daemon's write-fault injection layer.
  const bool want_tmpfs = GetParam();
  fs::create_directories(root_);
  bool mounted = false;
  if (want_tmpfs) {
    mounted = ::geteuid() == 0 && ::mount("tmpfs", root_.c_str(), "tmpfs", 0, "size=40m") == 0;
    if (!mounted) GTEST_SKIP() << "cannot mount a tmpfs here (not root?); the write-budget variant covers this";
  }
  // Uncompressed depth fills the disk in seconds (the sim's smooth depth compresses 20-fold).
  const std::string cfg = dir_.File("disk.json");
  // The disk guard off: this is the path of a disk that fills all the same (a wrong forecast,
  // another writer); ShootTest.TheDiskGuard* has the guard's own.
  std::ofstream(cfg) << (mounted ? R"({"compression": {"depth": "none"}, "disk": {"guard": false}})"
                                 : R"({"compression": {"depth": "none"}, "disk": {"guard": false}, "fault_write_budget_bytes": 30000000})");
  std::vector<std::string> extra = {"--config", cfg};
  {
    auto daemon = StartDaemon(extra);
    Child events({kDuetctl, "--server", Addr(), "events"}, dir_.File("events.log"));
    std::this_thread::sleep_for(std::chrono::seconds(1));
    ASSERT_EQ(Ctl("take arm --slate full").exit_code, 0);
    ASSERT_EQ(Ctl("take start --lead-ms 200").exit_code, 0);
    auto stop = Ctl("take stop --after 60");
    EXPECT_EQ(stop.exit_code, 1) << stop.output;
    EXPECT_NE(stop.output.find("disk full"), std::string::npos) << stop.output;
    auto status = Ctl("status");
    EXPECT_NE(status.output.find("failed"), std::string::npos) << status.output;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const std::string ev = ReadFileToString(dir_.File("events.log")).value_or("");
    EXPECT_NE(ev.find("failed"), std::string::npos) << ev;
    const std::string dir = OnlyTakeDir();
    auto m = ReadManifest(dir).value();
    EXPECT_EQ(m.state, "failed");
    EXPECT_NE(m.failure.find("disk full"), std::string::npos) << m.failure;
    for (const StreamRecord& s : m.streams) {
      const std::string path = dir + "/" + s.file;
      if (s.kind == "audio") {
        auto w = ReadWavSummary(path);
        ASSERT_TRUE(w.ok()) << s.name << ": " << w.status();
        EXPECT_EQ(w->frames, s.count);
      } else {
        auto map = MappedFile::Open(path).value();
        auto scan = mcap::Scan(map.view());
        ASSERT_TRUE(scan.ok()) << s.name;
        EXPECT_EQ(static_cast<int64_t>(scan->messages.size()), s.count);
      }
    }
    auto report = VerifyBundle(dir).value();
    EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
    // The daemon stays up and takes the next command.
    EXPECT_EQ(Ctl("status").exit_code, 0);
  }
  if (mounted) ::umount2(root_.c_str(), MNT_DETACH);
}

INSTANTIATE_TEST_SUITE_P(Disks, FullDiskTest, ::testing::Values(true, false),
                         [](const ::testing::TestParamInfo<bool>& i) {
                           return std::string(i.param ? "SmallTmpfs" : "WriteBudget");
                         });

}  // namespace
}  // namespace duet
