// duet_bench_sync: records takes on the simulated studio (real time, real files) and prints how
// exact they are: frame streams on the commanded frames, audio sample counts against the
// device's true drift, the slate clap's position in the conformed exports, and how long
// finalizing took (from the stop frame's time to a complete bundle). Usage: duet_bench_sync [--takes N] [--seconds S] [--root DIR]

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "daemon/bundle/bwf.h"
#include "daemon/core/config.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"

namespace {

int64_t PeakIndex(const std::vector<int32_t>& s, int64_t from, int64_t to) {
  int64_t best = from;
  for (int64_t i = std::max<int64_t>(from, 0); i < to && i < static_cast<int64_t>(s.size()); ++i) {
    if (std::llabs(s[static_cast<size_t>(i)]) > std::llabs(s[static_cast<size_t>(best)])) best = i;
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  int takes = 5;
  double seconds = 10;
  std::string root;
  CLI::App app{"duet_bench_sync"};
  app.add_option("--takes", takes, "takes to record")->capture_default_str();
  app.add_option("--seconds", seconds, "length of each take")->capture_default_str();
  app.add_option("--root", root, "bundle folder (default: a temporary one, removed)");
  CLI11_PARSE(app, argc, argv);
  const bool keep = !root.empty();
  if (root.empty()) {
    root = (std::filesystem::temp_directory_path() / "duet-bench-sync").string();
    std::filesystem::remove_all(root);
  }

  duet::StudioConfig config = duet::DefaultStudioConfig();
  config.root = root;
  auto built = duet::BuildStudio(config, duet::SystemClock::Get());
  if (!built.ok() || !(*built)->Start().ok()) {
    std::fprintf(stderr, "cannot start the simulated studio\n");
    return 1;
  }
  duet::Studio& studio = **built;
  if (!studio.WaitForLock(5000).ok()) {
    std::fprintf(stderr, "house timecode did not lock\n");
    return 1;
  }
  std::this_thread::sleep_for(std::chrono::seconds(3));

  const auto& rig = config.rigs[0];
  std::printf("simulated studio: house 30 fps, color %s fps, depth %s fps, mocap %s Hz, audio 48 kHz %+.0f ppm\n",
              rig.color_rate.ToString().c_str(), rig.depth_rate.ToString().c_str(),
              config.mocap.rate.ToString().c_str(), rig.audio_drift_ppm);
  std::printf("jitter: frames %.2f ms, mocap packets %.2f ms + loopback UDP, audio timestamps %.2f ms, house %.2f ms\n\n",
              rig.frame_jitter_ms, config.mocap.packet_jitter_ms, rig.audio_jitter_ms, config.world.house.jitter_ms);
  std::printf("%-5s %-12s %-13s %-22s %-24s %-10s %s\n", "take", "start", "frame streams", "audio count - truth",
              "clap offset (samples)", "done (s)", "verify");
  int exact_streams = 0, total_streams = 0, verified = 0;
  double worst_audio = 0, worst_clap = 0;
  uint64_t bytes = 0;
  const int64_t frames = std::llround(seconds * 30);
  for (int i = 0; i < takes; ++i) {
    if (!studio.Arm({.slate = "bench"}).ok()) return 1;
    // Start on a multiple of 120 house frames: the sim's clap lands 15 frames later.
    const double now = *studio.house().FrameAt(duet::SystemClock::Get()->Now());
    int64_t start = static_cast<int64_t>(std::ceil(now + 15));
    start += ((0 - start) % 120 + 120) % 120;
    auto label = duet::Timecode::FromFrames(start, config.world.house.rate)->ToString();
    auto t = studio.StartTake(label, 0);
    if (!t.ok() || !studio.StopTake({.at_label = duet::Timecode::FromFrames(start + frames, config.world.house.rate)->ToString()}).ok()) {
      std::fprintf(stderr, "take %d: %s\n", i, std::string(t.status().message()).c_str());
      return 1;
    }
    auto stop_ns = studio.house().MonoOfFrame(static_cast<double>(start + frames));
    auto done = studio.WaitForTake(t->id, 600000).value();
    const double finalize_s = (static_cast<double>(duet::SystemClock::Get()->Now()) - *stop_ns) / 1e9;
    auto m = duet::ReadManifest(done.path).value();
    int exact = 0, n = 0;
    double audio_err = 0;
    for (const auto& s : m.streams) {
      const std::string path = done.path + "/" + s.file;
      bytes += std::filesystem::file_size(path);
      if (s.kind == "audio") {
        const double truth = static_cast<double>(frames) / 30.0 * 48000 * (1 + rig.audio_drift_ppm * 1e-6);
        audio_err = std::max(audio_err, std::abs(static_cast<double>(s.count) - truth));
        continue;
      }
      ++n;
      if (s.count == s.expected_count && s.gaps.empty() && s.first_frame_timecode == label) ++exact;
    }
    std::string claps;
    for (const auto& e : m.exports) {
      if (e.kind != "audio") continue;
      auto samples = duet::ReadWavSamples(done.path + "/" + e.file, nullptr).value();
      const int64_t at = PeakIndex(samples, 20000, 28000) - 24000;
      worst_clap = std::max(worst_clap, std::abs(static_cast<double>(at)));
      claps += (claps.empty() ? "" : " ") + e.actor + ":" + std::to_string(at);
    }
    const bool ok = duet::VerifyBundle(done.path).value().ok;
    verified += ok;
    exact_streams += exact;
    total_streams += n;
    worst_audio = std::max(worst_audio, audio_err);
    char frame_col[32], audio_col[32];
    std::snprintf(frame_col, sizeof frame_col, "%d/%d exact", exact, n);
    std::snprintf(audio_col, sizeof audio_col, "max %.1f", audio_err);
    std::printf("%-5d %-12s %-13s %-22s %-24s %-10.2f %s\n", i + 1, label.c_str(), frame_col, audio_col,
                claps.c_str(), finalize_s, ok ? "ok" : "FAILED");
  }
  std::printf("\nframe streams on the commanded start and stop frames: %d/%d (%.0f %%)\n", exact_streams,
              total_streams, 100.0 * exact_streams / std::max(1, total_streams));
  std::printf("audio sample count against the device's true drift: worst %.1f samples\n", worst_audio);
  std::printf("slate clap in export/ against its true house time: worst %.0f samples at 48 kHz\n", worst_clap);
  std::printf("bundles verified: %d/%d; data written %.1f MB/s of take\n", verified, takes,
              static_cast<double>(bytes) / 1e6 / (seconds * takes));
  studio.Shutdown();
  if (!keep) std::filesystem::remove_all(root);
  return exact_streams == total_streams && verified == takes ? 0 : 1;
}
