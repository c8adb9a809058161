// Commands that cannot hurt a take: each finding of the commands issue tried as an operator
// would, with the real duetd on the simulated studio and the real duetctl. Take files are
// checked against take.json and VerifyBundle, not against what duetctl printed.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <filesystem>
#include <random>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/timecode.h"
#include "duet/base/unique_fd.h"
#include "duet/v1/studio.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "sim/sim_backends.h"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

namespace fs = std::filesystem;
using testing::Child;
using testing::kDuetctl;
using testing::kDuetd;

class CommandsTest : public testing::DaemonFixture {
 protected:
  // The recording take's start label and frame, from `take start --json`.
  struct Started {
    std::string id, label;
    int64_t frame = 0;
  };
  Started Start(const std::string& args = "--lead-ms 300") {
    auto r = CtlSplit("--json take start " + args);
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    const auto j = nlohmann::json::parse(r.out, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << r.out;
    if (j.is_discarded()) return {};
    return {j.value("id", ""), j["start"].value("label", ""), std::stoll(j["start"].value("frame", "0"))};
  }
  std::string TakeDir(const std::string& id) const { return root_ + "/" + id; }
  TakeManifest Manifest(const std::string& id) const {
    auto m = ReadManifest(TakeDir(id));
    EXPECT_TRUE(m.ok()) << m.status();
    return m.value_or(TakeManifest{});
  }
  std::string HouseNow() {
    auto j = nlohmann::json::parse(CtlSplit("--json status").out, nullptr, false);
    return j.is_discarded() ? "" : j["house_timecode"].value("label", "");
  }
};

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

// 1. A stop at the take's own start timecode was accepted and the take never stopped.
TEST_F(CommandsTest, Finding1AStopAtTheStartIsRefusedAndTheTakeStillStops) {
  auto daemon = StartDaemon();
  ASSERT_EQ(Ctl("take arm --slate at_start").exit_code, 0);
  const Started s = Start();
  auto at_start = Ctl("take stop --at " + s.label);
  EXPECT_EQ(at_start.exit_code, 1) << at_start.output;
  EXPECT_NE(at_start.output.find("not after the take's start"), std::string::npos) << at_start.output;
  EXPECT_EQ(Lines(at_start.output), 1) << at_start.output;
  // Still recording, and a plain stop ends it normally.
  EXPECT_NE(Ctl("status").output.find("recording"), std::string::npos);
  auto stop = Ctl("take stop");
  ASSERT_EQ(stop.exit_code, 0) << stop.output;
  const TakeManifest m = Manifest(s.id);
  EXPECT_EQ(m.state, "complete");
  EXPECT_GT(m.stop_frame, m.start_frame);
  EXPECT_LT(m.stop_frame - m.start_frame, 30 * 10);  // seconds, not a day
  EXPECT_TRUE(VerifyBundle(TakeDir(s.id))->ok);
}

// 2. `--after 0` and `--after -1` stopped the take at once; refused by duetctl (exit 2, nothing
// sent) and, for other clients, by the RPC (api/studio_service_test.cc).
TEST_F(CommandsTest, Finding2AfterZeroOrNegativeIsRefused) {
  auto daemon = StartDaemon();
  ASSERT_EQ(Ctl("take arm --slate after").exit_code, 0);
  const Started s = Start();
  for (const char* bad : {"0", "-1", "0f", "x", "nan"}) {
    auto r = Ctl(absl::StrCat("take stop --after=", bad));
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.output;
    EXPECT_NE(r.output.find("--after"), std::string::npos) << r.output;
  }
  EXPECT_NE(Ctl("status").output.find("recording"), std::string::npos);
  auto stop = Ctl("take stop --after 45f");
  ASSERT_EQ(stop.exit_code, 0) << stop.output;
  const TakeManifest m = Manifest(s.id);
  EXPECT_EQ(m.state, "complete");
  EXPECT_EQ(m.stop_frame - m.start_frame, 45);
}

// 3. A stop hours away was accepted; now a stop beyond max_take_s is refused naming it, a second
// stop may only be earlier, and a take with no stop stops itself at the longest take.
TEST_F(CommandsTest, Finding3AFarStopIsRefusedAndTheLongestTakeStopsItself) {
  auto daemon = StartDaemon({"--config", Config(R"({"max_take_s": 5})")});
  ASSERT_EQ(Ctl("take arm --slate far").exit_code, 0);
  const Started s = Start();
  auto far = Ctl("take stop --after 60");
  EXPECT_EQ(far.exit_code, 1) << far.output;
  EXPECT_NE(far.output.find("max_take_s 5 s"), std::string::npos) << far.output;
  const FrameRate rate = FrameRate::Parse("30").value();
  const std::string day_ago = Timecode::OfFrameCount(s.frame + 30 * 3600 * 3, rate).ToString();
  auto hours = Ctl("take stop --at " + day_ago);
  EXPECT_EQ(hours.exit_code, 1) << hours.output;
  EXPECT_NE(hours.output.find("max_take_s"), std::string::npos) << hours.output;
  ASSERT_EQ(Ctl("take stop --no-wait --after 3").exit_code, 0);
  auto later = Ctl("take stop --no-wait --after 3.5");
  EXPECT_EQ(later.exit_code, 1) << later.output;
  EXPECT_NE(later.output.find("may only be earlier"), std::string::npos) << later.output;
  auto earlier = Ctl("take stop --after 2.5");
  ASSERT_EQ(earlier.exit_code, 0) << earlier.output;
  TakeManifest m = Manifest(s.id);
  EXPECT_EQ(m.state, "complete");
  EXPECT_EQ(m.stop_frame - m.start_frame, 75);

  // No stop at all: the take stops at 5 s by itself, complete.
  ASSERT_EQ(Ctl("take arm --slate far").exit_code, 0);
  const Started t = Start();
  TakeManifest n;
  for (int i = 0; i < 150 && n.state != "complete"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    n = ReadManifest(TakeDir(t.id)).value_or(TakeManifest{});
  }
  EXPECT_EQ(n.state, "complete");
  EXPECT_EQ(n.stop_frame - n.start_frame, 150);
  EXPECT_TRUE(VerifyBundle(TakeDir(t.id))->ok);
  EXPECT_NE(Log().find("reached the longest take"), std::string::npos);
}

// 4. `--log-level WARN` (or bogus) logged nothing at all.
TEST_F(CommandsTest, Finding4LogLevelsInAnyCaseAndBadOnesRefused) {
  auto bogus = testing::Run(kDuetd + " --log-level bogus --listen " + Addr() + " --root " + root_);
  EXPECT_EQ(bogus.exit_code, 2) << bogus.output;
  EXPECT_NE(bogus.output.find("trace, debug, info, warn, error or off"), std::string::npos) << bogus.output;
  EXPECT_EQ(Lines(bogus.output), 1) << bogus.output;
  {
    auto daemon = StartDaemon({"--log-level", "INFO"});
    EXPECT_NE(Log().find("duetd listening on"), std::string::npos) << Log();
  }
  // WARN in another case: info lines are not logged, the daemon still runs.
  std::filesystem::remove(dir_.File("duetd.log"));
  auto daemon = StartDaemon({"--log-level", "Warn"});
  EXPECT_EQ(Ctl("status").exit_code, 0);
  EXPECT_EQ(Log().find("duetd listening on"), std::string::npos) << Log();
}

// 5. After take 999 the automatic number gave a take no command could name, and the slate stuck.
TEST_F(CommandsTest, Finding5TheThousandthTakeOfASlate) {
  auto daemon = StartDaemon();
  auto probe = CtlSplit("--json take arm --slate num");
  ASSERT_EQ(probe.exit_code, 0) << probe.err;
  const std::string day = nlohmann::json::parse(probe.out)["id"].get<std::string>().substr(0, 10);
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  fs::create_directories(root_ + "/" + day + "/num_999");
  auto arm = CtlSplit("--json take arm --slate num");
  ASSERT_EQ(arm.exit_code, 0) << arm.err;
  const std::string id = nlohmann::json::parse(arm.out)["id"];
  EXPECT_EQ(id, day + "/num_1000");
  EXPECT_EQ(Ctl("take show " + id).exit_code, 0);
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  auto next = CtlSplit("--json take arm --slate num");
  ASSERT_EQ(next.exit_code, 0) << next.err;
  EXPECT_EQ(nlohmann::json::parse(next.out)["id"], day + "/num_1001");
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  EXPECT_EQ(Ctl("take arm --slate num --take 1002").exit_code, 0);
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  // The last number: the slate is full, and the message says what to do.
  fs::create_directories(root_ + "/" + day + "/num_9999");
  auto full = Ctl("take arm --slate num");
  EXPECT_EQ(full.exit_code, 1) << full.output;
  EXPECT_NE(full.output.find("arm with another slate"), std::string::npos) << full.output;
  EXPECT_EQ(Ctl("take arm --slate num --take 10000").exit_code, 1);
  auto exists = Ctl("take arm --slate num --take 1000");
  EXPECT_EQ(exists.exit_code, 1);
  EXPECT_NE(exists.output.find("--overwrite"), std::string::npos) << exists.output;
}

// 6. Verify flagged every aborted take as corrupt.
TEST_F(CommandsTest, Finding6VerifyKnowsAbortedTakes) {
  auto daemon = StartDaemon();
  auto armed = CtlSplit("--json take arm --slate ab");
  ASSERT_EQ(armed.exit_code, 0);
  const std::string armed_id = nlohmann::json::parse(armed.out)["id"];
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  auto v1 = Ctl("take verify " + armed_id);
  EXPECT_EQ(v1.exit_code, 0) << v1.output;
  EXPECT_NE(v1.output.find("aborted while armed"), std::string::npos) << v1.output;

  ASSERT_EQ(Ctl("take arm --slate ab").exit_code, 0);
  const Started s = Start();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ASSERT_EQ(Ctl("take abort").exit_code, 0);
  auto v2 = Ctl("take verify " + s.id);
  EXPECT_EQ(v2.exit_code, 0) << v2.output;
  EXPECT_NE(v2.output.find("aborted while recording"), std::string::npos) << v2.output;
  EXPECT_NE(v2.output.find("A/color.mcap"), std::string::npos) << v2.output;
  // What it kept is checked: a damaged file fails it.
  const TakeManifest m = Manifest(s.id);
  ASSERT_FALSE(m.streams.empty());
  for (const StreamRecord& r : m.streams) EXPECT_FALSE(r.sha256.empty()) << r.name;
  {
    const std::string path = TakeDir(s.id) + "/" + m.streams[0].file;
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(path) / 2));
    f.put('\x5a');
  }
  auto v3 = Ctl("take verify " + s.id);
  EXPECT_EQ(v3.exit_code, 1) << v3.output;
  EXPECT_NE(v3.output.find("sha256 mismatch"), std::string::npos) << v3.output;
  // Finding 15: a chunk failing its CRC in a closed file is damage, not "MCAP is not closed".
  EXPECT_NE(v3.output.find("damaged: chunk at"), std::string::npos) << v3.output;
  EXPECT_EQ(v3.output.find("is not closed"), std::string::npos) << v3.output;
}

// 7. `events` and `monitor` exited 0 when duetd went away; Ctrl-C is the user's ending (0).
TEST_F(CommandsTest, Finding7StreamsExit3WhenDuetdGoesAwayAnd0OnCtrlC) {
  auto daemon = StartDaemon();
  {
    Child events({kDuetctl, "--server", Addr(), "events"}, dir_.File("events.log"));
    Child monitor({kDuetctl, "--server", Addr(), "monitor"}, dir_.File("monitor.log"));
    std::this_thread::sleep_for(std::chrono::seconds(1));
    events.Signal(SIGINT);
    monitor.Signal(SIGINT);
    EXPECT_EQ(events.Wait(), 0) << ReadFileToString(dir_.File("events.log")).value_or("");
    EXPECT_EQ(monitor.Wait(), 0) << ReadFileToString(dir_.File("monitor.log")).value_or("");
  }
  Child events({kDuetctl, "--server", Addr(), "events"}, dir_.File("events2.log"));
  Child monitor({kDuetctl, "--server", Addr(), "monitor"}, dir_.File("monitor2.log"));
  Child listen({"/bin/sh", "-c", CtlCommand("listen --actor A") + " > /dev/null"}, dir_.File("listen.log"));
  std::this_thread::sleep_for(std::chrono::seconds(1));
  daemon->Signal(SIGKILL);
  daemon->Wait();
  EXPECT_EQ(events.Wait(), 3) << ReadFileToString(dir_.File("events2.log")).value_or("");
  EXPECT_EQ(monitor.Wait(), 3) << ReadFileToString(dir_.File("monitor2.log")).value_or("");
  EXPECT_EQ(listen.Wait(), 3) << ReadFileToString(dir_.File("listen.log")).value_or("");
  EXPECT_NE(ReadFileToString(dir_.File("events2.log")).value_or("").find("went away"), std::string::npos);
}

// 8. `takes` was sorted by folder name, and a copied bundle was listed again under its id.
TEST_F(CommandsTest, Finding8TakesOldestFirstAndDuplicatesReported) {
  auto daemon = StartDaemon();
  std::vector<std::string> made;
  for (const char* slate : {"zulu", "alpha", "mike"}) {
    auto a = CtlSplit(absl::StrCat("--json take arm --slate ", slate));
    ASSERT_EQ(a.exit_code, 0);
    made.push_back(nlohmann::json::parse(a.out)["id"]);
    ASSERT_EQ(Ctl("take abort").exit_code, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // distinct arm times
  }
  const std::string copy = root_ + "/" + made[0] + " copy";
  fs::copy(root_ + "/" + made[0], copy, fs::copy_options::recursive);
  auto list = CtlSplit("--json takes");
  ASSERT_EQ(list.exit_code, 0) << list.err;
  const auto j = nlohmann::json::parse(list.out);
  std::vector<std::string> ids;
  for (const auto& t : j["takes"]) ids.push_back(t["id"]);
  EXPECT_EQ(ids, made);
  ASSERT_EQ(j["problems"].size(), 1u) << list.out;
  EXPECT_EQ(j["problems"][0]["path"], copy);
  EXPECT_NE(j["problems"][0]["problem"].get<std::string>().find("duplicate take id"), std::string::npos);
  EXPECT_NE(list.err.find("duplicate take id"), std::string::npos) << list.err;
  // Paged, in the same order; a take armed between the pages comes last, nothing twice.
  auto stub = v1::Studio::NewStub(grpc::CreateChannel(Addr(), grpc::InsecureChannelCredentials()));
  v1::ListTakesRequest req;
  req.set_page_size(2);
  std::vector<std::string> paged;
  for (int page = 0; page < 5; ++page) {
    grpc::ClientContext ctx;
    v1::ListTakesResponse r;
    ASSERT_TRUE(stub->ListTakes(&ctx, req, &r).ok());
    for (const auto& t : r.takes()) paged.push_back(t.id());
    if (page == 0) {
      ASSERT_EQ(Ctl("take arm --slate bravo").exit_code, 0);
      ASSERT_EQ(Ctl("take abort").exit_code, 0);
    }
    if (r.next_page_token().empty()) break;
    req.set_page_token(r.next_page_token());
  }
  made.push_back(made[0].substr(0, 11) + "bravo_001");
  EXPECT_EQ(paged, made);
  grpc::ClientContext ctx;
  v1::ListTakesResponse r;
  req.set_page_token("nonsense");
  EXPECT_EQ(stub->ListTakes(&ctx, req, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// 9. A port in use printed kilobytes of gRPC log after loading the models and locking the clock.
TEST_F(CommandsTest, Finding9APortInUseIsOneLineAtOnce) {
  UniqueFd busy(::socket(AF_INET, SOCK_STREAM, 0));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<uint16_t>(port_));
  ASSERT_EQ(::bind(busy.get(), reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(busy.get(), 1), 0);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = testing::Run(kDuetd + " --listen " + Addr() + " --root " + root_);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_EQ(Lines(r.output), 1) << r.output;
  EXPECT_LT(r.output.size(), 200u) << r.output;
  EXPECT_NE(r.output.find("Address already in use"), std::string::npos) << r.output;
  EXPECT_LT(s, 2.0);
  EXPECT_FALSE(fs::exists(root_));  // nothing was started
}

// 11 and 15: every duetctl --json prints JSON alone on stdout, in protobuf's JSON mapping.
TEST_F(CommandsTest, Finding11EveryJsonOutputParses) {
  auto daemon = StartDaemon();
  const auto parses = [&](const std::string& args, bool lines) {
    auto r = CtlSplit("--json " + args);
    EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 1) << args << ": " << r.err;
    std::istringstream in(r.out);
    std::string line;
    int objects = 0;
    if (lines) {
      while (std::getline(in, line)) {
        EXPECT_FALSE(nlohmann::json::parse(line, nullptr, false).is_discarded()) << args << ": " << line;
        ++objects;
      }
    } else {
      EXPECT_FALSE(nlohmann::json::parse(r.out, nullptr, false).is_discarded()) << args << ": " << r.out;
      objects = 1;
    }
    EXPECT_GT(objects, 0) << args;
    return nlohmann::json::parse(lines ? r.out.substr(0, r.out.find('\n')) : r.out, nullptr, false);
  };
  // `events` from before the take is armed: it sees the take's own changes, however late it
  // subscribes (a take already recording publishes nothing new until it stops).
  Child events({kDuetctl, "--server", Addr(), "--json", "events", "--max", "1"}, dir_.File("events.log"));
  const auto status = parses("status", false);
  EXPECT_TRUE(status["house_timecode"]["frame"].is_string()) << status.dump();  // int64 as a string
  parses("devices", false);
  parses("ready", false);
  const auto armed = parses("take arm --slate js", false);
  parses("take start --lead-ms 300", false);
  parses("monitor --refreshes 2", true);
  parses("snapshot --actor A --out " + dir_.File("a.jpg"), false);
  parses("take stop --no-wait --after 60", false);
  parses("take stop", false);
  const int events_exit = events.WaitFor(10000);
  EXPECT_EQ(events_exit, 0) << "events --max 1 saw no take change";
  const std::string events_out = ReadFileToString(dir_.File("events.log")).value_or("");
  EXPECT_EQ(Lines(events_out), 1) << events_out;
  EXPECT_FALSE(nlohmann::json::parse(events_out, nullptr, false).is_discarded()) << events_out;
  const std::string id = armed["id"];
  parses("take show " + id, false);
  parses("take verify " + id, false);
  parses("takes", false);
  parses("take arm --slate js", false);
  parses("take abort", false);
  const auto token = parses("token new --role observer --file " + dir_.File("tokens.json"), false);
  EXPECT_EQ(token["role"], "observer");
  EXPECT_EQ(CtlSplit("--json listen --actor A").exit_code, 2);  // raw PCM: no JSON to give
}

// 14. `events` never showed a device going DEGRADED: the studio publishes each device's health
// as status judges it, and the gRPC events carry it (DEVICE_HEALTH_DEGRADED).
TEST(CommandsStudioTest, Finding14EventsCarryDegradedDevices) {
  testing::TempDir dir;
  StudioConfig config = DefaultStudioConfig();
  config.root = dir.path();
  sim::SettingsIn(config.families).actors[1].frame_jitter_ms = 40;  // far past a quarter of B's frame period
  auto studio = BuildStudio(config, SystemClock::Get());
  ASSERT_TRUE(studio.ok()) << studio.status();
  auto events = (*studio)->events().Subscribe(4096);
  ASSERT_TRUE((*studio)->Start().ok());
  bool degraded = false;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (!degraded && std::chrono::steady_clock::now() < end) {
    auto e = events->Next(500, nullptr);
    if (!e || e->type != StudioEvent::Type::kDeviceFault) continue;
    if (e->device_id == "B/rig" && e->health == StudioEvent::Health::kDegraded) {
      degraded = true;
      EXPECT_FALSE(e->lost);
      EXPECT_NE(e->detail.find("B/"), std::string::npos) << e->detail;  // which stream, and why
    }
  }
  EXPECT_TRUE(degraded);
  (*studio)->Shutdown();
}

// 15. The smaller ones.
TEST_F(CommandsTest, Finding15SmallerOnes) {
  auto bogus = testing::Run(kDuetctl + " bogus");
  EXPECT_EQ(bogus.exit_code, 2);
  EXPECT_NE(bogus.output.find("unknown command 'bogus'"), std::string::npos) << bogus.output;
  auto token = testing::Run(kDuetctl + " token new --role operator --file " + dir_.File("tokens"));
  EXPECT_NE(token.output.find("added an operator token"), std::string::npos) << token.output;
  auto daemon = StartDaemon();
  auto monitor = Ctl("monitor --actor Z --refreshes 2");
  EXPECT_EQ(monitor.exit_code, 1) << monitor.output;
  EXPECT_NE(monitor.output.find("unknown actor \"Z\" (actors: A, B)"), std::string::npos) << monitor.output;
  auto listen = Ctl("listen --actor Z");
  EXPECT_EQ(listen.exit_code, 1) << listen.output;
  EXPECT_NE(listen.output.find("unknown actor \"Z\""), std::string::npos) << listen.output;
}

// The property: random start and stop arguments against a running duetd. Every take is refused
// or ends complete on a frame after its start and at most max_take_s after it, at the earliest
// stop that was accepted, and nothing is recorded past its stop.
TEST_F(CommandsTest, RandomStartAndStopArgumentsNeverHurtATake) {
  constexpr double kMaxTakeS = 3;
  auto daemon = StartDaemon({"--config", Config(R"({"max_take_s": 3, "preroll_s": 1, "sim": {"calm": true}})"), "--no-preview"});
  const FrameRate rate = FrameRate::Parse("30").value();
  const int64_t day = rate.frames_per_day();
  std::mt19937_64 rng(29);
  const auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  int combinations = 0, takes = 0, refused = 0;
  while (combinations < 200) {
    ASSERT_EQ(Ctl("take arm --slate prop").exit_code, 0);
    // A start: after a lead, or at a label anywhere in the day, or near now.
    std::string start_args = "--lead-ms 200";
    const double pick = uniform(0, 1);
    auto now = Timecode::Parse(HouseNow(), rate);
    ASSERT_TRUE(now.ok());
    if (pick < 0.3) {
      start_args = "--at " + Timecode::OfFrameCount(static_cast<int64_t>(uniform(0, static_cast<double>(day))), rate).ToString();
    } else if (pick < 0.5) {
      start_args = "--at " + Timecode::OfFrameCount(now->frames() + static_cast<int64_t>(uniform(-120, 30)), rate).ToString();
    }
    ++combinations;
    auto started = CtlSplit("--json take start " + start_args);
    if (started.exit_code != 0) {
      EXPECT_EQ(started.exit_code, 1) << start_args << ": " << started.err;
      ++refused;
      ASSERT_EQ(Ctl("take abort").exit_code, 0);
      continue;
    }
    const auto sj = nlohmann::json::parse(started.out);
    const std::string id = sj["id"];
    const int64_t start = std::stoll(sj["start"].value("frame", "0"));
    // A start accepted minutes ahead (at most 10): not waited for; aborted, and it kept nothing.
    if (auto at = Timecode::Parse(HouseNow(), rate); at.ok() && Timecode::NearestFrameCount(start % day, at->frames(), rate) -
                                                                         at->frames() > 90) {
      ASSERT_EQ(Ctl("take abort").exit_code, 0);
      EXPECT_EQ(Manifest(id).state, "aborted");
      continue;
    }
    std::optional<int64_t> accepted;  // the earliest stop accepted
    std::string tried = start_args;  // for the failure message
    const int stops = 2 + static_cast<int>(uniform(0, 7));
    for (int k = 0; k < stops; ++k) {
      std::string args;
      const double p = uniform(0, 1);
      if (p < 0.25) {
        args = "--at " + Timecode::OfFrameCount(static_cast<int64_t>(uniform(0, static_cast<double>(day))), rate).ToString();
      } else if (p < 0.5) {
        args = "--at " + Timecode::OfFrameCount(start + static_cast<int64_t>(uniform(-30, 90)), rate).ToString();
      } else if (p < 0.9) {
        // -10 to 10^6 seconds, most of them small.
        const double after = p < 0.7 ? uniform(-10, 10) : std::pow(10.0, uniform(-1, 6));
        args = absl::StrCat("--after=", after);
      } else {
        args = absl::StrCat("--after=", static_cast<int64_t>(uniform(-5, 90)), "f");
      }
      ++combinations;
      auto r = CtlSplit("--json take stop --no-wait " + args);
      tried += absl::StrCat("; stop ", args, " -> ", r.exit_code, " ", r.err);
      if (r.exit_code != 0) {
        EXPECT_TRUE(r.exit_code == 1 || r.exit_code == 2) << args << ": " << r.err;
        ++refused;
        continue;
      }
      const auto tj = nlohmann::json::parse(r.out, nullptr, false);
      ASSERT_FALSE(tj.is_discarded()) << r.out;
      const int64_t stop = std::stoll(tj["stop"].value("frame", "0"));
      EXPECT_GT(stop, start) << args;
      EXPECT_LE(stop - start, static_cast<int64_t>(kMaxTakeS * 30)) << args;
      if (accepted) {
        EXPECT_LT(stop, *accepted) << args << ": a second stop may only be earlier";
      }
      accepted = stop;
    }
    ++takes;
    TakeManifest m;
    for (int i = 0; i < 100 && m.state != "complete" && m.state != "failed"; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      m = ReadManifest(TakeDir(id)).value_or(TakeManifest{});
    }
    ASSERT_EQ(m.state, "complete") << id << " start " << start << ": " << tried;
    EXPECT_EQ(m.start_frame, start);
    EXPECT_GT(m.stop_frame, m.start_frame);
    EXPECT_LE(m.stop_frame - m.start_frame, static_cast<int64_t>(kMaxTakeS * 30));
    if (accepted) {
      EXPECT_EQ(m.stop_frame, *accepted) << id;
    }
    // Nothing past the stop: every video, depth and mocap stream holds exactly the take's frames
    // (calm sim: no gaps), which VerifyBundle checks against the files themselves.
    auto v = VerifyBundle(TakeDir(id));
    ASSERT_TRUE(v.ok());
    EXPECT_TRUE(v->ok) << id << ": " << (v->problems.empty() ? "" : v->problems[0]);
  }
  EXPECT_GT(takes, 10);
  EXPECT_GT(refused, 50);
  std::printf("%d combinations: %d takes, %d refused\n", combinations, takes, refused);
}

}  // namespace
}  // namespace duet
