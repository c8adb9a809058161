// duet_bench_throughput: how much studio the take writer sustains on this machine and disk.
//
// The simulated studio is scaled up step by step (depth size and rate, then more rigs). Each
// step records one take (30 s by default) with depth and mocap uncompressed, and one with the
// default compression (zstd on depth and mocap), in real time, to real files on the filesystem
// of --root, with the writers' periodic fdatasync as in production. A step passes when every
// stream of its take has zero drops and no gaps. Beside it, `dd if=/dev/zero bs=1M count=1024
// conv=fdatasync` on the same filesystem gives the disk's sequential write rate: once before the
// first step and again after every step, buffered and with oflag=direct, because on a shared or
// virtual disk one dd can be off by several times. The fraction of dd is taken against the
// median of the buffered runs and, per step, against the dd right after it.
//
// Before the steps, the bundle writer alone: four streams of 1280x800 depth frames (2 MB each)
// from memory into MCAP files with the recorder's writer, file mode, SHA-256 and CRC-32, half-
// second chunks and fdatasync every half second, one thread per stream and no simulated devices
// sharing the CPU: the bundle write throughput DESIGN.md section 8 compares with dd.
//
// The studio data rate is what the devices delivered, before compression: the bytes of every
// frame's payload and every sample in the take's files, per second of take. It prints the
// largest rate sustained with zero drops (and that as a fraction of dd and a multiple of the
// default studio's rate), the CPU left over (idle cores during the take), the time from stop
// frame to complete bundle, and where the writers spent their time (hashing, compression,
// copies into chunks, write and fdatasync calls; seconds of thread time per second of take).
//
// With --offload DIR, instead: the default studio records two takes back to back with
// `offload.targets: [DIR]` at the config's bandwidth cap (--offload-mb-s), so the first take is
// being copied (read from the take root, written, read back) while the second records; it prints
// the second take's drops and what the offload moved during it.
//
// Usage: duet_bench_throughput [--seconds S] [--root DIR] [--json] [--first-step N] [--max-step N]
//                              [--writer-only] [--offload DIR [--offload-mb-s R]]

#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "duet/base/file.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"
#include "duet/base/log_to_stderr.h"

namespace {

namespace fs = std::filesystem;
using duet::StreamRecord;

struct Step {
  std::string name;
  int rigs = 2;
  int depth_w = 640, depth_h = 480, depth_fps = 30;
};

const std::vector<Step> kSteps = {
    {"default studio (2 rigs, depth 640x480@30)", 2, 640, 480, 30},
    {"2 rigs, depth 1280x720@30", 2, 1280, 720, 30},
    {"2 rigs, depth 1280x720@60", 2, 1280, 720, 60},
    {"3 rigs, depth 1280x720@60", 3, 1280, 720, 60},
    {"3 rigs, depth 1280x800@60", 3, 1280, 800, 60},
    {"4 rigs, depth 1280x720@60", 4, 1280, 720, 60},
    {"4 rigs, depth 1280x800@60", 4, 1280, 800, 60},
    {"4 rigs, depth 1280x800@90", 4, 1280, 800, 90},
    {"5 rigs, depth 1280x720@90", 5, 1280, 720, 90},
    {"5 rigs, depth 1280x800@90", 5, 1280, 800, 90},
    {"6 rigs, depth 1280x800@90", 6, 1280, 800, 90},
};

// Busy and total jiffies of all CPUs.
std::pair<uint64_t, uint64_t> CpuTimes() {
  std::ifstream f("/proc/stat");
  std::string cpu;
  uint64_t v[10] = {};
  f >> cpu;
  for (uint64_t& x : v) f >> x;
  uint64_t total = 0;
  for (uint64_t x : v) total += x;
  const uint64_t idle = v[3] + v[4];
  return {total - idle, total};
}

struct ProfileSnapshot {
  int64_t hash = 0, compress = 0, copy = 0, write = 0, sync = 0, bytes = 0;
  static ProfileSnapshot Now() {
    const duet::WriteProfile& p = duet::ProcessWriteProfile();
    return {p.hash_ns.load(), p.compress_ns.load(), p.copy_ns.load(), p.write_ns.load(), p.sync_ns.load(),
            p.bytes.load()};
  }
};

struct TakeResult {
  bool complete = false;
  std::string failure;
  int64_t drops = 0, gaps = 0;
  std::string first_drop;
  double seconds = 0;
  double delivered_mb_s = 0;  // before compression
  double stored_mb_s = 0;     // bytes that reached the files, per second
  double stop_to_complete_s = 0;
  double cpu_idle_cores = 0;
  double device_log_mb_s = 0;  // devicelog/ bytes per second of take (with --device-log)
  int64_t device_log_dropped = 0;
  ProfileSnapshot profile;    // seconds of thread time, per second of take (in ns per s)
};

// Payload bytes the devices delivered into the take's files.
int64_t DeliveredBytes(const std::string& dir, const duet::TakeManifest& m) {
  int64_t total = 0;
  for (const StreamRecord& s : m.streams) {
    const std::string path = dir + "/" + s.file;
    if (s.kind == "audio") {
      const int64_t bytes_per_sample = s.sample_format == "s16" ? 2 : s.sample_format == "s24" ? 3 : 4;
      total += s.count * bytes_per_sample;
      continue;
    }
    auto map = duet::MappedFile::Open(path);
    if (!map.ok()) continue;
    auto scan = duet::mcap::Scan(map->view());
    if (!scan.ok()) continue;
    for (const auto& msg : scan->messages) total += static_cast<int64_t>(msg.data.size());
  }
  return total;
}

void SleepUntilMono(double t_ns) {
  const double wait = t_ns - static_cast<double>(duet::SystemClock::Get()->Now());
  if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<int64_t>(wait)));
}

TakeResult RecordOne(duet::Studio* studio, const std::string& slate, double seconds, bool keep = false) {
  TakeResult r;
  if (!studio->Arm({.slate = slate}).ok()) return r;
  auto started = studio->StartTake(std::nullopt, 300);
  if (!started.ok()) {
    r.failure = std::string(started.status().message());
    return r;
  }
  // CPU and writer time over the take's recording (start to stop).
  const auto start_ns = studio->house().MonoOfFrame(static_cast<double>(*started->start_frame));
  if (start_ns) SleepUntilMono(*start_ns);
  const auto cpu0 = CpuTimes();
  const ProfileSnapshot p0 = ProfileSnapshot::Now();
  auto stopping = studio->StopTake({.after_seconds = seconds});
  if (!stopping.ok()) {
    r.failure = std::string(stopping.status().message());
    return r;
  }
  const auto stop_ns = studio->house().MonoOfFrame(static_cast<double>(*stopping->stop_frame));
  if (stop_ns) SleepUntilMono(*stop_ns);
  const auto cpu1 = CpuTimes();
  const ProfileSnapshot p1 = ProfileSnapshot::Now();
  auto done = studio->WaitForTake(started->id, 600000);
  const auto end = duet::SystemClock::Get()->Now();
  if (!done.ok()) {
    r.failure = std::string(done.status().message());
    return r;
  }
  if (stop_ns) r.stop_to_complete_s = static_cast<double>(end - static_cast<duet::MonoNs>(*stop_ns)) / 1e9;
  r.complete = done->state == duet::TakeState::kComplete;
  r.failure = done->failure;
  const double cores = static_cast<double>(std::thread::hardware_concurrency());
  r.cpu_idle_cores = cores * (1.0 - static_cast<double>(cpu1.first - cpu0.first) /
                                        static_cast<double>(std::max<uint64_t>(1, cpu1.second - cpu0.second)));
  r.seconds = seconds;
  r.profile = {p1.hash - p0.hash, p1.compress - p0.compress, p1.copy - p0.copy, p1.write - p0.write,
               p1.sync - p0.sync, p1.bytes - p0.bytes};
  auto m = duet::ReadManifest(done->path);
  if (!m.ok()) return r;
  for (const StreamRecord& s : m->streams) {
    for (const auto& [cause, n] : s.drops) {
      if (n > 0 && r.first_drop.empty()) r.first_drop = s.name + " " + cause;
      r.drops += n;
    }
    r.gaps += static_cast<int64_t>(s.gaps.size());
    if (!s.gaps.empty() && r.first_drop.empty()) r.first_drop = s.name + " gap " + s.gaps[0].cause;
  }
  const double take_s = static_cast<double>(m->stop_frame - m->start_frame) / studio->house().rate().fps();
  r.delivered_mb_s = static_cast<double>(DeliveredBytes(done->path, *m)) / take_s / 1e6;
  int64_t stored = 0;
  for (const StreamRecord& s : m->streams) {
    std::error_code ec;
    stored += static_cast<int64_t>(fs::file_size(done->path + "/" + s.file, ec));
  }
  r.stored_mb_s = static_cast<double>(stored) / take_s / 1e6;
  int64_t logged = 0;
  for (const duet::DeviceLogRecord& d : m->device_logs) {
    std::error_code ec;
    if (!d.file.empty()) logged += static_cast<int64_t>(fs::file_size(done->path + "/" + d.file, ec));
    for (const auto& [seam, n] : d.dropped) r.device_log_dropped += n;
  }
  r.device_log_mb_s = static_cast<double>(logged) / take_s / 1e6;
  if (!keep) fs::remove_all(done->path);  // the next step needs the room
  return r;
}

// One `dd` of 1 GiB onto root, ending with fdatasync; `direct` adds oflag=direct (no page cache).
double DdMbPerS(const std::string& root, bool direct) {
  const std::string file = root + "/dd-bench.bin";
  const std::string cmd = "dd if=/dev/zero of='" + file + "' bs=1M count=1024 conv=fdatasync status=none" +
                          (direct ? " oflag=direct" : "");
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fs::remove(file);
  return rc == 0 ? 1024.0 * 1024 * 1024 / s / 1e6 : 0;
}

// The dd runs of one bench run, buffered and direct, in the order they ran.
struct DdRuns {
  std::vector<double> buffered, direct;

  // Runs both once and returns the buffered figure.
  double Run(const std::string& root) {
    buffered.push_back(DdMbPerS(root, false));
    direct.push_back(DdMbPerS(root, true));
    return buffered.back();
  }
  static double Median(std::vector<double> v) {
    std::erase(v, 0.0);  // a dd that failed
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
  }
  static std::string Summary(const std::vector<double>& v) {
    std::string out = absl::StrFormat("median %.0f MB/s of", Median(v));
    for (double x : v) out += absl::StrFormat(" %.0f", x);
    return out;
  }
};

// The writer alone (see the top): `streams` threads each write `bytes_per_stream` of 2 MB
// messages; returns the payload MB/s over the wall time from the first write to the last close.
struct WriterAlone {
  double mb_s = 0;
  std::string failure;
};
WriterAlone WriterAloneMbPerS(const std::string& root, int streams, int64_t bytes_per_stream) {
  constexpr size_t kFrame = 1280 * 800 * 2;
  constexpr int kFramesPerChunk = 45;  // half a second at 90 fps
  // 24 distinct frames (48 MB, more than the caches hold), pseudo-random: nothing is all zeros.
  std::vector<std::string> frames(24, std::string(kFrame, '\0'));
  uint64_t x = 88172645463325252ull;
  for (std::string& f : frames) {
    for (size_t i = 0; i + 8 <= f.size(); i += 8) {
      x ^= x << 13, x ^= x >> 7, x ^= x << 17;
      std::memcpy(f.data() + i, &x, 8);
    }
  }
  std::vector<std::string> failures(static_cast<size_t>(streams));
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> threads;
  for (int k = 0; k < streams; ++k) {
    threads.emplace_back([&, k] {
      std::string& failure = failures[static_cast<size_t>(k)];
      const std::string path = absl::StrFormat("%s/writer-alone-%d.mcap", root, k);
      auto file = duet::WritableFile::Create(path, nullptr, /*direct=*/true);
      if (!file.ok()) {
        failure = std::string(file.status().message());
        return;
      }
      auto w = duet::mcap::Writer::Open(std::move(*file), duet::mcap::WriterOptions{"", "duet"});
      if (!w.ok()) {
        failure = std::string(w.status().message());
        return;
      }
      auto schema = (*w)->AddSchema("foxglove.RawImage", "protobuf", "");
      auto channel = schema.ok() ? (*w)->AddChannel(*schema, "/bench/depth", "protobuf") : schema.status();
      if (!channel.ok()) {
        failure = std::string(channel.status().message());
        return;
      }
      const std::string header(64, 'h');  // the serialized fields before the payload
      auto last_sync = std::chrono::steady_clock::now();
      absl::Status s;
      int64_t written = 0;
      for (uint32_t n = 0; s.ok() && written < bytes_per_stream; ++n) {
        const std::string& f = frames[(n + static_cast<uint32_t>(k) * 5) % frames.size()];
        s = (*w)->WriteParts(*channel, n, n, n, {header, f});
        written += static_cast<int64_t>(f.size());
        if (s.ok() && n % kFramesPerChunk == kFramesPerChunk - 1) s = (*w)->FlushChunk();
        if (s.ok() && std::chrono::steady_clock::now() - last_sync >= std::chrono::milliseconds(500)) {
          last_sync = std::chrono::steady_clock::now();
          s = (*w)->Sync();
        }
      }
      if (s.ok()) s = (*w)->Close();
      if (!s.ok()) failure = std::string(s.message());
      w->reset();
      fs::remove(path);
    });
  }
  for (std::thread& t : threads) t.join();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WriterAlone r;
  for (const std::string& f : failures) {
    if (!f.empty() && r.failure.empty()) r.failure = f;
  }
  r.mb_s = static_cast<double>(bytes_per_stream) * streams / wall / 1e6;
  return r;
}

// The default studio's take while the one before it is copied to `target`; what the copy moved.
int OffloadBeside(const std::string& root, const std::string& target, double mb_s, double seconds, bool json_out) {
  duet::StudioConfig c = duet::ParseStudioConfig("{}").value();
  c.root = root;
  c.options.offload.targets = {target};
  c.options.offload.max_bytes_per_s = mb_s * 1e6;
  auto studio = duet::BuildStudio(c, duet::SystemClock::Get());
  if (!studio.ok() || !(*studio)->Start().ok() || !(*studio)->WaitForLock(10000).ok()) {
    std::fprintf(stderr, "the studio did not start\n");
    return 1;
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));  // clock-fit history
  const TakeResult first = RecordOne(studio->get(), "first", seconds, /*keep=*/true);
  if (!first.complete) {
    std::fprintf(stderr, "the first take did not complete: %s\n", first.failure.c_str());
    return 1;
  }
  const auto listed = (*studio)->ListTakes();
  const std::string first_id = listed.empty() ? "" : listed.back().id;
  const auto copied = [&]() -> std::pair<int64_t, std::string> {
    auto t = (*studio)->GetTake(first_id);
    if (!t.ok() || t->first.offload.empty()) return {0, "?"};
    return {t->first.offload[0].bytes_done, t->first.offload[0].state};
  };
  // The copy's progress every 100 ms from the second take's arm until it is verified.
  const auto t0 = std::chrono::steady_clock::now();
  const auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::atomic<bool> done{false};
  double copy_begin_s = -1, copy_end_s = -1;
  int64_t copy_bytes = 0;
  std::string final_state = "?";
  std::thread poll([&] {
    while (!done.load() || (final_state != "verified" && final_state != "failed" && since() < 600)) {
      const auto [bytes, state] = copied();
      if (state == "copying" && copy_begin_s < 0) copy_begin_s = since();
      if (bytes > copy_bytes) copy_bytes = bytes;
      if ((state == "verified" || state == "failed") && copy_end_s < 0) copy_end_s = since();
      final_state = state;
      if (copy_end_s >= 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  const TakeResult second = RecordOne(studio->get(), "second", seconds);
  const double take_end_s = since();
  done = true;
  poll.join();
  (*studio)->Shutdown();
  if (copy_begin_s < 0) copy_begin_s = 0;  // copying before the first sample
  const double copy_s = copy_end_s > copy_begin_s ? copy_end_s - copy_begin_s : 0;
  const double moved_mb = static_cast<double>(copy_bytes) / 1e6;
  const bool clean = second.complete && second.drops == 0 && second.gaps == 0;
  if (json_out) {
    std::printf("%s\n", nlohmann::json{{"offload_cap_mb_s", mb_s},
                                       {"take_seconds", seconds},
                                       {"second_take_zero_drops", clean},
                                       {"second_take_drops", second.drops},
                                       {"second_take_gaps", second.gaps},
                                       {"second_take_delivered_mb_s", second.delivered_mb_s},
                                       {"first_take_mb", moved_mb},
                                       {"first_take_offload", final_state},
                                       {"copy_began_s", copy_begin_s},
                                       {"copy_ended_s", copy_end_s},
                                       {"second_take_ended_s", take_end_s},
                                       {"copy_mb_s", copy_s > 0 ? moved_mb / copy_s : 0.0}}
                                .dump(2)
                                .c_str());
  } else {
    std::printf("default studio, %.0f s takes, the first offloaded to %s (cap %.0f MB/s) while the second records\n", seconds,
                target.c_str(), mb_s);
    std::printf("second take: %s, delivered %.1f MB/s, stop->complete %.2f s\n",
                clean ? "zero drops" : ("DROPS: " + (second.failure.empty() ? second.first_drop : second.failure)).c_str(),
                second.delivered_mb_s, second.stop_to_complete_s);
    std::printf("offload of the first take: %.0f MB %s, copying from %.1f s to %.1f s after the second take's arm "
                "(which ended at %.1f s): %.1f MB/s of take (each byte is read from the take root, written and read back, "
                "all against the cap)\n",
                moved_mb, final_state.c_str(), copy_begin_s, copy_end_s, take_end_s, copy_s > 0 ? moved_mb / copy_s : 0.0);
  }
  return clean && final_state == "verified" ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  duet::LogToStderr();
  CLI::App app{"duet_bench_throughput: the largest simulated studio the take writer sustains"};
  double seconds = 30;
  std::string root;
  bool json_out = false;
  int max_step = static_cast<int>(kSteps.size());
  int first_step = 1;
  app.add_option("--seconds", seconds, "seconds per take (at least 30 for a figure to quote)")->check(CLI::Range(2.0, 600.0));
  app.add_option("--root", root, "take root (default: a temporary folder under /var/tmp)");
  app.add_flag("--json", json_out, "print one JSON object");
  bool device_log = false;
  app.add_flag("--device-log", device_log, "every take with device logs (devicelog/): what logging costs");
  app.add_option("--max-step", max_step, "stop after this many steps")->check(CLI::Range(1, static_cast<int>(kSteps.size())));
  app.add_option("--first-step", first_step, "start at this step (1: the default studio)")
      ->check(CLI::Range(1, static_cast<int>(kSteps.size())));
  bool writer_only = false;
  app.add_flag("--writer-only", writer_only, "measure the bundle writer alone (and dd), no studio steps");
  std::string offload_dir;
  double offload_mb_s = duet::OffloadOptions{}.max_bytes_per_s / 1e6;
  app.add_option("--offload", offload_dir, "a folder on another disk: two default-studio takes, the first copied there during the second");
  app.add_option("--offload-mb-s", offload_mb_s, "the offload's bandwidth cap (MB/s, 0: none)")->check(CLI::Range(0.0, 1e5));
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);
  bool own_root = false;
  if (root.empty()) {
    char tmpl[] = "/var/tmp/duet-bench.XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) return 1;
    root = tmpl;
    own_root = true;
  }
  fs::create_directories(root);
  if (!offload_dir.empty()) {
    fs::create_directories(offload_dir);
    const int rc = OffloadBeside(root, fs::absolute(offload_dir).string(), offload_mb_s, seconds, json_out);
    if (own_root) fs::remove_all(root);
    return rc;
  }
  auto say = [&](const std::string& line) {
    if (!json_out) std::printf("%s\n", line.c_str()), std::fflush(stdout);
  };
  DdRuns dd_runs;
  dd_runs.Run(root);
  char line[512];
  std::snprintf(line, sizeof line, "dd bs=1M count=1024 conv=fdatasync on %s: %.0f MB/s (oflag=direct: %.0f MB/s)",
                root.c_str(), dd_runs.buffered.back(), dd_runs.direct.back());
  say(line);
  double sustained_dd_after = 0;  // the dd right after the step that set sustained[0]
  // The writer alone: 4 GiB in four streams, then dd again beside it.
  const WriterAlone alone = WriterAloneMbPerS(root, 4, int64_t{1} << 30);
  dd_runs.Run(root);
  if (alone.failure.empty()) {
    std::snprintf(line, sizeof line,
                  "bundle writer alone (4 streams of 2 MB frames, MCAP, SHA-256 + CRC-32, fdatasync every 0.5 s): "
                  "%.0f MB/s; dd after it %.0f MB/s (direct %.0f)",
                  alone.mb_s, dd_runs.buffered.back(), dd_runs.direct.back());
  } else {
    std::snprintf(line, sizeof line, "bundle writer alone failed: %s", alone.failure.c_str());
  }
  say(line);
  nlohmann::json steps = nlohmann::json::array();
  double sustained[2] = {0, 0};  // uncompressed, compressed
  double default_rate = 0;
  bool failed[2] = {false, false};
  for (int i = first_step - 1; !writer_only && i < max_step && !(failed[0] && failed[1]); ++i) {
    const Step& step = kSteps[static_cast<size_t>(i)];
    for (int compressed = 0; compressed < 2; ++compressed) {
      if (failed[compressed]) continue;
      // `step.rigs` actors of the default studio (A, B, P2, ...), each with the step's depth.
      nlohmann::json actors = nlohmann::json::array();
      for (int k = 0; k < step.rigs; ++k) {
        actors.push_back({{"depth_width", step.depth_w}, {"depth_height", step.depth_h}, {"depth_rate", step.depth_fps}});
      }
      duet::StudioConfig c = duet::ParseStudioConfig(nlohmann::json{{"actors", actors}}.dump()).value();
      c.root = root;
      c.options.device_log.always = device_log;
      if (!compressed) {
        c.options.compression.depth = duet::mcap::Compression::kNone;
        c.options.compression.mocap = duet::mcap::Compression::kNone;
      }
      auto studio = duet::BuildStudio(c, duet::SystemClock::Get());
      if (!studio.ok() || !(*studio)->Start().ok() || !(*studio)->WaitForLock(10000).ok()) {
        std::fprintf(stderr, "%s: the studio did not start\n", step.name.c_str());
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::seconds(2));  // clock-fit history
      const TakeResult r = RecordOne(studio->get(), compressed ? "zstd" : "raw", seconds);
      (*studio)->Shutdown();
      const double dd_after = compressed ? 0 : dd_runs.Run(root);
      const bool clean = r.complete && r.drops == 0 && r.gaps == 0 && r.device_log_dropped == 0;
      if (clean && r.delivered_mb_s > sustained[compressed]) {
        sustained[compressed] = r.delivered_mb_s;
        if (!compressed) sustained_dd_after = dd_after;
      }
      if (i == 0 && compressed == 1) default_rate = r.delivered_mb_s;
      if (!clean) failed[compressed] = true;
      const double per_s = 1e9 * r.seconds;
      std::snprintf(line, sizeof line,
                    "%-44s %-12s delivered %6.1f MB/s  stored %6.1f MB/s  %s  stop->complete %.2f s  "
                    "idle %.2f cores  writer s/s: hash %.3f compress %.3f copy %.3f write %.3f fdatasync %.3f%s%s",
                    step.name.c_str(), compressed ? "zstd" : "uncompressed", r.delivered_mb_s, r.stored_mb_s,
                    clean ? "zero drops" : ("DROPS: " + (r.failure.empty() ? r.first_drop : r.failure)).c_str(),
                    r.stop_to_complete_s, r.cpu_idle_cores, r.profile.hash / per_s, r.profile.compress / per_s,
                    r.profile.copy / per_s, r.profile.write / per_s, r.profile.sync / per_s,
                    device_log ? absl::StrFormat("  device log %.1f MB/s, %d records dropped", r.device_log_mb_s,
                                                 r.device_log_dropped).c_str()
                               : "",
                    dd_after > 0 ? absl::StrFormat("  dd after: %.0f MB/s (direct %.0f)", dd_after,
                                                   dd_runs.direct.back()).c_str()
                                 : "");
      say(line);
      steps.push_back({{"step", step.name},
                       {"compression", compressed ? "default" : "none"},
                       {"delivered_mb_s", r.delivered_mb_s},
                       {"stored_mb_s", r.stored_mb_s},
                       {"zero_drops", clean},
                       {"drops", r.drops},
                       {"first_drop", r.first_drop},
                       {"stop_to_complete_s", r.stop_to_complete_s},
                       {"cpu_idle_cores", r.cpu_idle_cores},
                       {"device_log_mb_s", r.device_log_mb_s},
                       {"device_log_dropped", r.device_log_dropped},
                       {"dd_after_mb_s", dd_after},
                       {"dd_direct_after_mb_s", compressed ? 0.0 : dd_runs.direct.back()},
                       {"writer_s_per_s",
                        {{"hash", r.profile.hash / per_s},
                         {"compress", r.profile.compress / per_s},
                         {"copy", r.profile.copy / per_s},
                         {"write", r.profile.write / per_s},
                         {"fdatasync", r.profile.sync / per_s}}}});
    }
  }
  if (own_root) fs::remove_all(root);
  const double dd = DdRuns::Median(dd_runs.buffered);
  const double dd_direct = DdRuns::Median(dd_runs.direct);
  const double fraction = dd > 0 ? sustained[0] / dd : 0;
  const double fraction_direct = dd_direct > 0 ? sustained[0] / dd_direct : 0;
  const double fraction_beside = sustained_dd_after > 0 ? sustained[0] / sustained_dd_after : 0;
  auto rate = [](double v) {
    if (v <= 0) return std::string("none of the steps run");
    char b[32];
    std::snprintf(b, sizeof b, "%.1f MB/s", v);
    return std::string(b);
  };
  char ratio[96] = "the default studio was not run";
  if (default_rate > 0) {
    std::snprintf(ratio, sizeof ratio, "%.1fx the default studio's %.1f MB/s", sustained[1] / default_rate, default_rate);
  }
  const double writer_fraction = dd > 0 ? alone.mb_s / dd : 0;
  say("dd buffered: " + DdRuns::Summary(dd_runs.buffered));
  say("dd oflag=direct: " + DdRuns::Summary(dd_runs.direct));
  std::snprintf(line, sizeof line,
                "sustained with zero drops: %s uncompressed (%.0f %% of the median dd, %.0f %% of the dd after its step, "
                "%.0f %% of the median direct dd), %s with compression; %s%s",
                rate(sustained[0]).c_str(), 100 * fraction, 100 * fraction_beside, 100 * fraction_direct,
                rate(sustained[1]).c_str(), ratio, failed[0] && failed[1] ? "" : " (the largest step passed: the limit is further)");
  if (!writer_only) say(line);
  std::snprintf(line, sizeof line, "bundle writer alone: %.0f MB/s, %.0f %% of the median dd, %.0f %% of the median direct dd",
                alone.mb_s, 100 * writer_fraction, dd_direct > 0 ? 100 * alone.mb_s / dd_direct : 0.0);
  say(line);
  if (json_out) {
    nlohmann::json out{{"sustained_mb_s", sustained[0]},
                       {"compressed_sustained_mb_s", sustained[1]},
                       {"dd_mb_s", dd},
                       {"fraction_of_dd", fraction},
                       {"writer_alone_mb_s", alone.mb_s},
                       {"writer_alone_fraction_of_dd", writer_fraction},
                       {"dd_runs_mb_s", dd_runs.buffered},
                       {"dd_direct_mb_s", dd_direct},
                       {"dd_direct_runs_mb_s", dd_runs.direct},
                       {"fraction_of_direct_dd", fraction_direct},
                       {"dd_after_sustained_step_mb_s", sustained_dd_after},
                       {"fraction_of_dd_after_sustained_step", fraction_beside},
                       {"default_studio_mb_s", default_rate},
                       {"seconds_per_take", seconds},
                       {"root", root},
                       {"steps", steps}};
    std::printf("%s\n", out.dump(2).c_str());
  }
  return 0;
}
