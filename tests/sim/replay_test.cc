// Replay: a take recorded on the simulated studio with its device logs, replayed on virtual time
// through the same parsing code, gives the same files (MCAP, WAV, exports) and the same take.json
// but for the fields that say when and by what it was written.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sndfile.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "daemon/replay/device_log_set.h"
#include "daemon/replay/replay.h"
#include "daemon/service/studio_service.h"
#include "daemon/service/vicon_triggers.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/service_take.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

// A small simulated studio that logs every seam from start-up, so the log reaches back past
// every clock fit's window.
constexpr char kConfig[] = R"({
  "device_log": {"enabled": true, "preroll_s": 60},
  "actors": [
    {"name": "A", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48},
    {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}
  ]
})";

// Records one take through the Studio service (so the console commands are logged as the gRPC
// server logs them): armed, started 300 ms ahead, stopped after `seconds`.
TakeInfo RecordTake(const std::string& root, double seconds) {
  auto config = ParseStudioConfig(kConfig);
  EXPECT_TRUE(config.ok()) << config.status();
  config->root = root;
  auto studio = BuildStudio(*config, SystemClock::Get());
  EXPECT_TRUE(studio.ok()) << studio.status();
  EXPECT_TRUE((*studio)->Start().ok());
  EXPECT_TRUE((*studio)->WaitForLock(5000).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  auto done = testing::RecordServiceTake(studio->get(), seconds, "replayed");
  EXPECT_TRUE(done.ok()) << done.status();
  (*studio)->Shutdown();
  return *done;
}

TEST(ReplayTest, ASimTakeReplaysToTheSameFiles) {
  testing::TempDir original, replayed;
  const TakeInfo take = RecordTake(original.path(), 2.0);
  ASSERT_EQ(take.state, TakeState::kComplete) << take.failure;

  ReplayOptions o;
  o.log_dir = take.path;
  o.root = replayed.path();
  auto r = RunReplay(o);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->takes.size(), 1u);
  EXPECT_EQ(r->takes[0].id, take.id);  // the logged wall time dates it as the original
  EXPECT_EQ(r->takes[0].state, "complete");
  EXPECT_EQ(r->commands, 3u);
  const std::string again = r->takes[0].path;
  EXPECT_FALSE(fs::exists(again + "/devicelog"));

  // Every data file byte for byte (by its SHA-256, path by path) and take.json but for the fields
  // a replay may change.
  EXPECT_EQ(testing::ReplayDigest(again).value(), testing::ReplayDigest(take.path).value())
      << testing::ManifestDiff(take.path, again);
  auto report = VerifyBundle(again);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->ok) << (report->problems.empty() ? "" : report->problems[0]);
}

// A take that Vicon started and stopped (capture triggers, XML over UDP) replays from the
// logged datagrams through the same parsing and the same studio calls, to the same files.
TEST(ReplayTest, AViconTriggeredTakeReplaysToTheSameFiles) {
  testing::TempDir original, replayed;
  auto config = ParseStudioConfig(R"({
    "device_log": {"enabled": true, "preroll_s": 60},
    "triggers": {"vicon": {"listen": "127.0.0.1:0"}},
    "actors": [
      {"name": "A", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48},
      {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}]})");
  ASSERT_TRUE(config.ok()) << config.status();
  config->root = original.path();
  auto studio = BuildStudio(*config, SystemClock::Get());
  ASSERT_TRUE(studio.ok()) << studio.status();
  ASSERT_TRUE((*studio)->Start().ok());
  ASSERT_TRUE((*studio)->WaitForLock(5000).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  auto triggers = ViconTriggers::Start(studio->get(), config->vicon_triggers, SystemClock::Get());
  ASSERT_TRUE(triggers.ok()) << triggers.status();
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  auto send = [&](const ViconTrigger& t) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons((*triggers)->listen_port());
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const std::string bytes = FormatViconTrigger(t).value();
    ASSERT_EQ(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
              static_cast<ssize_t>(bytes.size()));
  };
  ViconTrigger start;
  start.name = "ROM A/01";
  start.delay_ms = 300;
  start.packet_id = 41;
  send(start);
  std::optional<TakeInfo> take;
  for (int i = 0; i < 300 && !take; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (auto c = (*studio)->Snapshot().current_take; c && c->state == TakeState::kRecording) take = c;
  }
  ASSERT_TRUE(take.has_value()) << "the CaptureStart started no take";
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  ViconTrigger stop;
  stop.type = ViconTrigger::Type::kStop;
  stop.result = "SUCCESS";
  stop.name = start.name;
  stop.delay_ms = 100;
  stop.packet_id = 42;
  send(stop);
  auto done = (*studio)->WaitForTake(take->id, 20000);
  ::close(fd);
  ASSERT_TRUE(done.ok()) << done.status();
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;
  triggers->reset();
  (*studio)->Shutdown();
  ASSERT_TRUE(fs::exists(done->path + "/devicelog/vicon-trigger.mcap"));

  ReplayOptions o;
  o.log_dir = done->path;
  o.root = replayed.path();
  auto r = RunReplay(o);  // no socket is bound, nothing is sent
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->takes.size(), 1u);
  EXPECT_EQ(r->takes[0].id, done->id);
  EXPECT_EQ(r->takes[0].state, "complete");
  EXPECT_EQ(testing::ReplayDigest(r->takes[0].path).value(), testing::ReplayDigest(done->path).value())
      << testing::ManifestDiff(done->path, r->takes[0].path);
}

// tests/replay/<log> replayed into `root`: its one take.
absl::StatusOr<ReplayedTake> ReplayCheckedIn(const std::string& log, const std::string& root,
                                                   ReplayResult* result = nullptr) {
  ReplayOptions o;
  o.log_dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/" + log;
  o.root = root;
  auto r = RunReplay(o);
  if (!r.ok()) return r.status();
  if (r->takes.size() != 1) return absl::InternalError(absl::StrCat(log, ": ", r->takes.size(), " takes replayed, not 1"));
  if (result != nullptr) *result = *r;
  return r->takes[0];
}

// The logs checked into tests/replay/<name>/ (README.md there): each replayed, its bundle's digest
// against expected.txt, which the recording wrote from the original take. DUET_REPLAY_BLESS=1
// rewrites expected.txt from the replay instead (a change meant to alter what Duet writes).
class ReplayCheckedInTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ReplayCheckedInTest, ReplaysToItsCheckedInChecksums) {
  const std::string dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/" + GetParam();
  testing::TempDir out;
  ReplayResult result;
  auto take = ReplayCheckedIn(GetParam(), out.path(), &result);
  ASSERT_TRUE(take.ok()) << take.status();
  auto digest = testing::ReplayDigest(take->path);
  ASSERT_TRUE(digest.ok()) << digest.status();
  if (const char* bless = std::getenv("DUET_REPLAY_BLESS"); bless != nullptr && std::string(bless) == "1") {
    ASSERT_TRUE(WriteFileAtomically(dir + "/expected.txt", *digest).ok());
    GTEST_SKIP() << "blessed " << dir << "/expected.txt";
  }
  const std::string want = ReadFileToString(dir + "/expected.txt").value();
  EXPECT_EQ(*digest, want) << "the replay of " << dir << " no longer writes what expected.txt says; if that is meant, "
                           << "re-bless (tests/replay/README.md). Its take.json:\n"
                           << testing::ComparableManifest(take->path).value_or("?");
  EXPECT_LT(result.wall_s, static_cast<double>(result.virtual_ns) / 1e9) << "slower than real time";
}

// Issue 30, item 6: a BWF holds the microphone's bytes as the PCM gave them. The JACK logs capture
// FLOAT_LE; every float of each BWF is, bit for bit, the one the logged read held at that sample of
// the stream (its first_device_index on), where they used to pass through full-scale int32 and
// lose the low bits of quiet samples.
TEST(ReplayNativeAudioTest, EachBwfHoldsTheMicrophonesBytesAsRead) {
  for (const std::string log : {"jack", "jack_mics_ltc"}) {
    const std::string dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/" + log;
    testing::TempDir out;
    auto take = ReplayCheckedIn(log, out.path());
    ASSERT_TRUE(take.ok()) << take.status();
    auto m = ManifestFromJson(ReadFileToString(take->path + "/take.json").value());
    ASSERT_TRUE(m.ok()) << m.status();
    auto logs = DeviceLogSet::Load(dir);
    ASSERT_TRUE(logs.ok()) << logs.status();
    int checked = 0;
    for (const StreamRecord& s : m->streams) {
      if (s.kind != "audio") continue;
      ASSERT_EQ(s.sample_format, "f32") << log << " " << s.name;
      ASSERT_TRUE(s.gaps.empty()) << log << " " << s.name;
      // Every float the PCM gave for this microphone's channel, in the order read.
      const int channel = s.name.ends_with("/main") ? 0 : 1;
      std::vector<float> read;
      auto cursor = logs.value()->For(s.actor + "/mics")->Read();
      for (const ReplayRecord* rec = cursor->Peek(); rec != nullptr; cursor->Next(), rec = cursor->Peek()) {
        devicelog::v1::PcmRead pcm;
        if (rec->seam != "pcm" || !ParseRecord(*rec, &pcm)) continue;
        ASSERT_EQ(pcm.format(), "FLOAT_LE");
        for (int64_t f = 0; f < pcm.frames(); ++f) {
          float v = 0;
          std::memcpy(&v, pcm.payload().data() + (static_cast<size_t>(f) * pcm.channels() + static_cast<size_t>(channel)) * 4, 4);
          read.push_back(v);
        }
      }
      SF_INFO info{};
      SNDFILE* sf = sf_open((take->path + "/" + s.file).c_str(), SFM_READ, &info);
      ASSERT_NE(sf, nullptr) << s.file;
      std::vector<float> bwf(static_cast<size_t>(info.frames));
      ASSERT_EQ(sf_readf_float(sf, bwf.data(), info.frames), info.frames);
      sf_close(sf);
      ASSERT_GE(s.first_device_index, 0);
      ASSERT_LE(static_cast<size_t>(s.first_device_index) + bwf.size(), read.size()) << log << " " << s.name;
      EXPECT_EQ(std::memcmp(bwf.data(), read.data() + s.first_device_index, bwf.size() * sizeof(float)), 0)
          << log << " " << s.name << ": the BWF is not the PCM's bytes from sample " << s.first_device_index;
      ++checked;
    }
    EXPECT_EQ(checked, 4) << log;
  }
}

// Issue 30, item 6: a BWF's digest is its samples' (the data chunk's payload), hashed while the
// writer wrote them, so finalize reads no BWF back. It is the SHA-256 of the bytes from
// data_offset on, as a shell would take it; a changed sample fails `take verify`, and so does a
// take that claims the older schema (every file hashed whole).
TEST(ReplayNativeAudioTest, ABwfsDigestIsItsSamplesHashedAsWritten) {
  testing::TempDir out;
  auto take = ReplayCheckedIn("sim", out.path());
  ASSERT_TRUE(take.ok()) << take.status();
  auto m = ReadManifest(take->path);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->schema_version, 2);
  int wavs = 0;
  for (const StreamRecord& s : m->streams) {
    if (s.kind != "audio") continue;
    ++wavs;
    const std::string path = take->path + "/" + s.file;
    const std::string bytes = ReadFileToString(path).value();
    ASSERT_GT(s.data_offset, 44);
    const std::string samples = bytes.substr(static_cast<size_t>(s.data_offset));
    EXPECT_EQ(samples.size(), static_cast<size_t>(s.count) * 3) << s.name;  // s24, mono
    Sha256 h;
    h.Update(samples.data(), samples.size());
    EXPECT_EQ(h.FinishHex(), s.sha256) << s.name;
    EXPECT_NE(Sha256File(path).value(), s.sha256) << s.name << ": the whole file is not what is hashed";
  }
  EXPECT_EQ(wavs, 4);
  for (const ExportRecord& e : m->exports) {
    if (e.kind == "audio") EXPECT_EQ(WavDataSha256(take->path + "/" + e.file).value(), e.sha256) << e.file;
  }
  ASSERT_TRUE(VerifyBundle(take->path).value().ok);
  // One sample changed.
  const std::string main = take->path + "/A/main.wav";
  std::string bytes = ReadFileToString(main).value();
  const StreamRecord* a_main = nullptr;
  for (const StreamRecord& s : m->streams) {
    if (s.name == "A/mic/main") a_main = &s;
  }
  ASSERT_NE(a_main, nullptr);
  bytes[static_cast<size_t>(a_main->data_offset) + 3000] ^= 0x01;
  ASSERT_TRUE(WriteFileAtomically(main, bytes).ok());
  auto bad = VerifyBundle(take->path).value();
  EXPECT_FALSE(bad.ok);
  bool named = false;
  for (const std::string& p : bad.problems) named |= p.find("A/mic/main: sha256 mismatch") != std::string::npos;
  EXPECT_TRUE(named);
}

// The LTC on an input of each microphone PCM: both ends of every BWF placed by it, while the
// same rig without it (`jack`) is cut through the timestamp fits.
TEST(ReplayMicsLtcTest, TheMicrophonesAreCutOnTheirOwnLtc) {
  for (const auto& [log, cut] : std::vector<std::pair<std::string, std::string>>{{"jack_mics_ltc", "ltc"}, {"jack", "clock_fit"}}) {
    testing::TempDir out;
    auto take = ReplayCheckedIn(log, out.path());
    ASSERT_TRUE(take.ok()) << take.status();
    auto text = ReadFileToString(take->path + "/take.json");
    ASSERT_TRUE(text.ok());
    auto m = ManifestFromJson(*text);
    ASSERT_TRUE(m.ok()) << m.status();
    int audio = 0;
    for (const StreamRecord& s : m->streams) {
      if (s.kind != "audio") continue;
      ++audio;
      EXPECT_EQ(s.start_cut, cut) << log << " " << s.name;
      EXPECT_EQ(s.stop_cut, cut) << log << " " << s.name;
    }
    EXPECT_EQ(audio, 4) << log;
  }
}

// Faults on replay (docs/replay.md#faults): each replays a checked-in log with one fault and
// checks what the take must then be.
struct Faulted {
  std::string path;
  std::string plain_path;  // the same log's take without the fault
  TakeManifest manifest;
  // What `take verify` finds in the faulted take that it does not find in the same log's take
  // without the fault (a short JACK take's read-time audio clock can already be a few hundred
  // ppm off nominal, issue 7).
  std::vector<std::string> new_problems;
};

std::vector<std::string> VerifyProblems(const std::string& log, const std::vector<std::string>& faults,
                                        const std::string& root, std::string* path, TakeManifest* manifest) {
  ReplayOptions o;
  o.log_dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/" + log;
  o.root = root;
  o.faults = faults;
  auto r = RunReplay(o);
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok() || r->takes.size() != 1) return {"no replayed take"};
  if (path != nullptr) *path = r->takes[0].path;
  if (manifest != nullptr) *manifest = ReadManifest(r->takes[0].path).value();
  return VerifyBundle(r->takes[0].path).value().problems;
}

Faulted ReplayWithFaults(const std::string& log, std::vector<std::string> faults, const testing::TempDir& out) {
  Faulted f;
  const std::vector<std::string> problems = VerifyProblems(log, faults, out.path() + "/faulted", &f.path, &f.manifest);
  const std::vector<std::string> baseline = VerifyProblems(log, {}, out.path() + "/plain", &f.plain_path, nullptr);
  for (const std::string& p : problems) {
    if (std::find(baseline.begin(), baseline.end(), p) == baseline.end()) f.new_problems.push_back(p);
  }
  return f;
}

const StreamRecord* StreamOf(const TakeManifest& m, const std::string& name) {
  for (const StreamRecord& s : m.streams) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

int64_t GapTotal(const StreamRecord& s, const std::string& cause = "") {
  int64_t n = 0;
  for (const GapRecord& g : s.gaps) {
    if (cause.empty() || g.cause == cause) n += g.count;
  }
  return n;
}

// Every stream but `except` (a prefix: "A/") as it would be without the fault: nothing missing.
void ExpectUntouched(const TakeManifest& m, const std::string& except) {
  for (const StreamRecord& s : m.streams) {
    if (s.name.starts_with(except) || s.kind == "audio") continue;
    EXPECT_EQ(s.count, s.expected_count) << s.name;
    EXPECT_TRUE(s.gaps.empty()) << s.name;
  }
}

// Nothing that reached the writers before a fault is lost: in every MCAP of the faulted take the
// messages of its first `before_s` seconds (from each file's first message) are the unfaulted
// take's, byte for byte, and each WAV's first `before_s` seconds of samples too. Times are
// seconds after the start: the checked-in logs' StartTake asked for a 300 ms lead
// (tests/support/service_take.h), so a fault at AT_S after it lies AT_S - 0.3 s into the take;
// the tests pass AT_S - 0.35.
void ExpectKeptBefore(const Faulted& f, double before_s) {
  ASSERT_FALSE(f.plain_path.empty());
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(f.plain_path)) {
    const std::string rel = fs::relative(e.path(), f.plain_path).string();
    if (!e.is_regular_file() || rel.starts_with("export/")) continue;
    const std::string faulted = f.path + "/" + rel;
    if (rel.ends_with(".mcap")) {
      auto plain_map = MappedFile::Open(e.path().string());
      auto faulted_map = MappedFile::Open(faulted);
      ASSERT_TRUE(plain_map.ok() && faulted_map.ok()) << rel;
      auto plain = mcap::Scan(plain_map->view());
      auto got = mcap::Scan(faulted_map->view());
      ASSERT_TRUE(plain.ok() && got.ok()) << rel;
      if (plain->messages.empty()) continue;
      const uint64_t until = plain->messages[0].log_time + static_cast<uint64_t>(before_s * 1e9);
      size_t i = 0;
      for (; i < plain->messages.size() && plain->messages[i].log_time < until; ++i) {
        ASSERT_LT(i, got->messages.size()) << rel << ": message " << i << " lost";
        EXPECT_EQ(got->messages[i].log_time, plain->messages[i].log_time) << rel << " message " << i;
        EXPECT_EQ(got->messages[i].data, plain->messages[i].data) << rel << " message " << i;
      }
      EXPECT_GT(i, 0u) << rel;
      ++files;
    } else if (rel.ends_with(".wav")) {
      WavSummary ps, gs;
      auto plain = ReadWavSamples(e.path().string(), &ps);
      auto got = ReadWavSamples(faulted, &gs);
      ASSERT_TRUE(plain.ok() && got.ok()) << rel;
      const size_t n = std::min(plain->size(), static_cast<size_t>(before_s * ps.sample_rate) * ps.channels);
      ASSERT_GE(got->size(), n) << rel;
      EXPECT_TRUE(std::equal(plain->begin(), plain->begin() + static_cast<std::ptrdiff_t>(n), got->begin()))
          << rel << ": its first " << before_s << " s differ";
      ++files;
    }
  }
  EXPECT_GT(files, 0);
}

TEST(ReplayFaultTest, DroppedFramesAreGapsOfWhatWasLost) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"drop:A/rig@frames:10"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  const StreamRecord* color = StreamOf(f.manifest, "A/color");
  ASSERT_NE(color, nullptr);
  EXPECT_GT(GapTotal(*color, "missing"), 0);
  EXPECT_EQ(color->count + GapTotal(*color), color->expected_count);
  ExpectUntouched(f.manifest, "A/");
}

TEST(ReplayFaultTest, DuplicatedFramesAreWrittenOnce) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"dup:A/rig@frames:10"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  const StreamRecord* color = StreamOf(f.manifest, "A/color");
  ASSERT_NE(color, nullptr);
  EXPECT_EQ(color->count, color->expected_count);
  EXPECT_TRUE(color->gaps.empty());
  ExpectUntouched(f.manifest, "A/");
}

TEST(ReplayFaultTest, ReorderedDatagramsStillMakeEveryMocapFrame) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"reorder:mocap@udp:5"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  const StreamRecord* mocap = StreamOf(f.manifest, "mocap");
  ASSERT_NE(mocap, nullptr);
  EXPECT_EQ(mocap->count + GapTotal(*mocap), mocap->expected_count);
}

TEST(ReplayFaultTest, TimestampJitterWithinTheGateLosesNothing) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"jitter:A/rig@frames:1"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  ExpectUntouched(f.manifest, "");
}

TEST(ReplayFaultTest, AClockStepKeepsTheTakeWhole) {
  testing::TempDir out;
  // 0.7 s into the take, after its audio start cut has settled: the audio line is held through
  // the take, so the cut of its end still matches its start.
  Faulted f = ReplayWithFaults("sim", {"step:A/rig:1.0:50"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  for (const char* name : {"A/color", "A/depth", "A/face"}) {
    const StreamRecord* s = StreamOf(f.manifest, name);
    ASSERT_NE(s, nullptr);
    EXPECT_EQ(s->count + GapTotal(*s), s->expected_count) << name;
  }
  ExpectUntouched(f.manifest, "A/");
    ExpectKeptBefore(f, 0.65);
}

TEST(ReplayFaultTest, AnUnpluggedRigIsAGapOfItsAbsence) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"unplug:A/rig:1.0:0.5"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  const StreamRecord* color = StreamOf(f.manifest, "A/color");  // 30 fps
  ASSERT_NE(color, nullptr);
  EXPECT_NEAR(static_cast<double>(GapTotal(*color)), 15, 2);
  EXPECT_EQ(color->count + GapTotal(*color), color->expected_count);
  const StreamRecord* mic = StreamOf(f.manifest, "A/mic/main");  // 16 kHz
  ASSERT_NE(mic, nullptr);
  EXPECT_NEAR(static_cast<double>(GapTotal(*mic)), 8000, 800);
  ExpectUntouched(f.manifest, "A/");
  ExpectKeptBefore(f, 0.65);
}

TEST(ReplayFaultTest, AnOverrunIsAGapOfWhatWasLost) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("jack", {"xrun:A/mics:0.4"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  const StreamRecord* mic = StreamOf(f.manifest, "A/mic/main");
  ASSERT_NE(mic, nullptr);
  EXPECT_NEAR(static_cast<double>(GapTotal(*mic)), 4800, 960);  // 100 ms at 48 kHz
  const StreamRecord* other = StreamOf(f.manifest, "B/mic/main");
  ASSERT_NE(other, nullptr);
  EXPECT_TRUE(other->gaps.empty());
  ExpectKeptBefore(f, 0.05);
}

TEST(ReplayFaultTest, LtcLostMidTakeFreeRunsAndRelocks) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("jack", {"ltc-loss:house-tc:0.2:0.7"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  std::vector<std::string> types;
  for (const auto& e : f.manifest.timecode_events) types.push_back(e.type);
  EXPECT_EQ(types, (std::vector<std::string>{"free_running", "locked"}));
  ExpectUntouched(f.manifest, "");
}

TEST(ReplayFaultTest, AFullDiskFailsTheTakeAndKeepsWhatWasWritten) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"disk-full:400000"}, out);
  EXPECT_EQ(f.manifest.state, "failed");
  EXPECT_FALSE(f.manifest.failure.empty());
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
}

// A disk whose every write takes 200 ms (of virtual time) costs time, not data: each writer
// waits for its own writes while its ring holds what comes meanwhile, and writes it in one go.
TEST(ReplayFaultTest, ASlowDiskCostsTimeNotData) {
  testing::TempDir out;
  Faulted f = ReplayWithFaults("sim", {"slow-disk:200"}, out);
  ASSERT_EQ(f.manifest.state, "complete") << f.manifest.failure;
  EXPECT_TRUE(f.new_problems.empty()) << f.new_problems[0];
  ExpectUntouched(f.manifest, "");
  auto data_lines = [](const std::string& dir) {
    std::string digest = testing::ReplayDigest(dir).value();
    digest.pop_back();
    return digest.substr(0, digest.rfind('\n'));  // sorted: take.json's line comes last
  };
  EXPECT_EQ(data_lines(f.path), data_lines(f.plain_path));
  for (const StreamRecord& s : f.manifest.streams) {
    for (const auto& [cause, n] : s.drops) EXPECT_EQ(n, 0) << s.name << " dropped " << n << " (" << cause << ")";
  }
}

TEST(ReplayFaultTest, AFaultNamingNoDeviceIsRefused) {
  testing::TempDir out;
  ReplayOptions o;
  o.log_dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/sim";
  o.root = out.path();
  o.faults = {"unplug:C/rig:0.5:0.5"};
  auto r = RunReplay(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(std::string(r.status().message()).find("no device C/rig"), std::string::npos) << r.status();
  o.faults = {"explode:A/rig"};
  EXPECT_EQ(RunReplay(o).status().code(), absl::StatusCode::kInvalidArgument);
}

// Virtual time does not depend on the machine: the same log replayed twice, the second time with
// both cores kept busy (as a parallel build would), writes the same take.
TEST(ReplayTest, TheSameLogReplaysTheSameUnderLoad) {
  const std::string dir = std::string(DUET_SOURCE_DIR) + "/tests/replay/sim_dropout";
  auto replay = [&](const std::string& root) -> std::string {
    ReplayOptions o;
    o.log_dir = dir;
    o.root = root;
    auto r = RunReplay(o);
    if (!r.ok() || r->takes.size() != 1) return "replay failed: " + std::string(r.status().message());
    return testing::ReplayDigest(r->takes[0].path).value_or("no digest");
  };
  testing::TempDir quiet, loaded;
  const std::string first = replay(quiet.path());
  std::atomic<bool> stop{false};
  std::vector<std::thread> load;
  for (unsigned i = 0; i < std::max(2u, std::thread::hardware_concurrency()); ++i) {
    load.emplace_back([&stop, i] {
      volatile uint64_t x = i;
      while (!stop.load(std::memory_order_relaxed)) x = x * 6364136223846793005ULL + 1442695040888963407ULL;
    });
  }
  const std::string second = replay(loaded.path());
  stop = true;
  for (auto& t : load) t.join();
  EXPECT_EQ(first, second);
}

INSTANTIATE_TEST_SUITE_P(Replay, ReplayCheckedInTest,
                         ::testing::Values("sim", "sim_dropout", "jack", "jack_ltc_lost", "jack_mics_ltc"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

}  // namespace
}  // namespace duet
