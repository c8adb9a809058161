// duet_bench_sync: records takes on the simulated studio (real time, real files) and checks what
// is in the files against the simulation's truth, not what the manifest says:
//   - every color frame's burnt-in frame and house numbers, every depth frame's index pixels,
//     every face frame's weights and every mocap frame's hips position against the frame the
//     sim produced for the slot the file puts it in (the offset is in frames of the stream);
//   - the slate clap in every microphone's BWF against where it belongs: the device sample the
//     sim put it on, counted from the device sample nearest the start frame's true time (the
//     offset is in samples, 0 when the cut is sample-exact);
//   - sample counts against the device's true drift, the clap in export/, and how long
//     finalizing took (from the stop frame's time to a complete bundle).
// The studio is the hostile default (drifting clocks, latency, two-sided jitter with outliers,
// counters that wrap and restart); --calm runs the calm one for comparison.
// Usage: duet_bench_sync [--takes N] [--seconds S] [--calm] [--root DIR]

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/config.h"
#include "duet/time/cut.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "duet/v1/face.pb.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"
#include "duet/motion/studio_skeleton.h"
#include "sim/burnin.h"
#include "sim/sim.h"
#include "sim/sim_backends.h"
#include "duet/base/log_to_stderr.h"

namespace {

using duet::StreamRecord;

int64_t PeakIndex(const std::vector<int32_t>& s, int64_t from, int64_t to) {
  int64_t best = std::max<int64_t>(from, 0);
  for (int64_t i = best; i < to && i < static_cast<int64_t>(s.size()); ++i) {
    if (std::llabs(s[static_cast<size_t>(i)]) > std::llabs(s[static_cast<size_t>(best)])) best = i;
  }
  return best;
}

struct StreamCheck {
  bool exact = false;       // every slot present once, each holding the sim's frame for it
  int64_t worst_offset = 0; // frames between what a slot holds and what belongs there
  int64_t checked = 0;
  std::string problem;
};

int ActorIndex(const duet::StudioConfig& c, const std::string& actor) {
  for (size_t i = 0; i < c.actors.size(); ++i) {
    if (c.actors[i].name == actor) return static_cast<int>(i);
  }
  return -1;
}

// A's hips in Vicon world metres at true time t, as the sim's Tracker streams them.
duet::motion::Vec3 HipsAt(const duet::sim::SimWorld& world, int actor, double t_ns) {
  const auto w = duet::motion::ForwardKinematicsWorld(
      duet::motion::StudioSkeleton(),
      duet::sim::ActorPose(world, actor, duet::sim::kActorPitchHz[actor % 2], t_ns));
  duet::motion::Vec3 p = duet::motion::BvhToViconPosition(w.position[0]);
  for (double& v : p) v /= 1000;
  return p;
}

// Which frame of the sim a message holds, as an offset from `slot` (0 when right); nullopt when
// it matches none nearby.
std::optional<int64_t> ContentOffset(const duet::StreamRecord& s, const duet::StudioConfig& config,
                                     const duet::sim::SimWorld& world, const duet::SlotGrid& grid,
                                     const duet::mcap::Message& msg, int64_t* slot) {
  const duet::FrameRate& house = world.house_rate();
  const duet::Rational rate = [&] {
    if (s.kind == "mocap") return config.mocap_rate;
    const auto& actor = config.actors[static_cast<size_t>(ActorIndex(config, s.actor))];
    return s.kind == "depth" ? actor.depth.rate : actor.color.rate;
  }();
  // True time of slot k: house position k * R / r.
  auto slot_time = [&](int64_t k) {
    return world.TrueTimeOfHouseFrame(static_cast<double>(k) * static_cast<double>(rate.den) * house.num() /
                                      (static_cast<double>(rate.num) * house.den()));
  };
  if (s.kind == "color") {
    foxglove::CompressedImage img;
    if (!img.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size()))) return std::nullopt;
    *slot = img.stream_frame();
    int w = 0, h = 0;
    auto luma = duet::sim::DecodeJpegToGrey(img.data(), &w, &h);
    if (!luma.ok()) return std::nullopt;
    const duet::sim::BurntNumbers burnt = duet::sim::ReadBurnIn(luma->data(), w, w);
    // The house number burnt in must be the house frame the slot lies in.
    if (static_cast<int64_t>(burnt.house_frame) != grid.HouseFrameOf(static_cast<int64_t>(burnt.stream_frame))) {
      return std::nullopt;
    }
    return static_cast<int64_t>(burnt.stream_frame) - *slot;
  }
  if (s.kind == "depth") {
    foxglove::RawImage img;
    if (!img.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size())) || img.data().size() < 4) {
      return std::nullopt;
    }
    *slot = img.stream_frame();
    const auto* px = reinterpret_cast<const uint8_t*>(img.data().data());
    const int64_t k = static_cast<int64_t>(static_cast<uint32_t>(px[0] | px[1] << 8 | px[2] << 16 | px[3] << 24));
    return k - *slot;
  }
  if (s.kind == "face") {
    duet::v1::FaceWeights m;
    if (!m.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size()))) return std::nullopt;
    *slot = m.stream_frame();
    const int a = ActorIndex(config, s.actor);
    for (int64_t d : {0, -1, 1, -2, 2, -3, 3}) {
      const std::vector<float> truth = duet::sim::FaceWeights(world, a, duet::sim::SettingsIn(config.families).actors[static_cast<size_t>(a)].voice_pitch_hz,
                                                              slot_time(*slot + d));
      if (static_cast<int>(truth.size()) != m.weights_size()) return std::nullopt;
      bool same = true;
      for (size_t i = 0; i < truth.size() && same; ++i) same = truth[i] == m.weights(static_cast<int>(i));
      if (same) return d;
    }
    return std::nullopt;
  }
  // Mocap: actor A's hips.
  foxglove::FrameTransforms m;
  if (!m.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size()))) return std::nullopt;
  *slot = m.stream_frame();
  for (const auto& tf : m.transforms()) {
    if (tf.child_frame_id() != "A_Hips") continue;
    for (int64_t d : {0, -1, 1, -2, 2, -3, 3}) {
      const duet::motion::Vec3 p = HipsAt(world, 0, slot_time(*slot + d));
      if (std::abs(p[0] - tf.translation().x()) < 1e-9 && std::abs(p[1] - tf.translation().y()) < 1e-9 &&
          std::abs(p[2] - tf.translation().z()) < 1e-9) {
        return d;
      }
    }
  }
  return std::nullopt;
}

StreamCheck CheckFrameStream(const std::string& bundle, const StreamRecord& s, const duet::StudioConfig& config,
                             const duet::sim::SimWorld& world, int64_t start, int64_t stop) {
  StreamCheck c;
  const duet::Rational rate = s.kind == "mocap" ? config.mocap_rate
                              : s.kind == "depth" ? config.actors[static_cast<size_t>(ActorIndex(config, s.actor))].depth.rate
                                                  : config.actors[static_cast<size_t>(ActorIndex(config, s.actor))].color.rate;
  const duet::SlotGrid grid(rate, world.house_rate());
  auto map = duet::MappedFile::Open(bundle + "/" + s.file);
  if (!map.ok()) {
    c.problem = "cannot open";
    return c;
  }
  auto scan = duet::mcap::Scan(map->view());
  if (!scan.ok()) {
    c.problem = "cannot read";
    return c;
  }
  int64_t expect_slot = grid.FirstSlot(start);
  const int64_t end_slot = grid.FirstSlot(stop);
  bool ok = true;
  for (const auto& msg : scan->messages) {
    int64_t slot = 0;
    const auto off = ContentOffset(s, config, world, grid, msg, &slot);
    ++c.checked;
    if (slot != expect_slot) {
      if (c.problem.empty()) c.problem = "slot " + std::to_string(slot) + " where " + std::to_string(expect_slot) + " was due";
      ok = false;
      expect_slot = slot;
    }
    ++expect_slot;
    if (!off) {
      if (c.problem.empty()) c.problem = "slot " + std::to_string(slot) + " holds no frame of the sim nearby";
      ok = false;
      c.worst_offset = std::max<int64_t>(c.worst_offset, 99);
      continue;
    }
    if (*off != 0) ok = false;
    c.worst_offset = std::max<int64_t>(c.worst_offset, std::llabs(*off));
  }
  if (expect_slot != end_slot) {
    ok = false;
    if (c.problem.empty()) c.problem = "ends at slot " + std::to_string(expect_slot) + ", stop at " + std::to_string(end_slot);
  }
  c.exact = ok;
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  duet::LogToStderr();
  int takes = 5;
  double seconds = 10;
  bool calm = false;
  std::string root;
  CLI::App app{"duet_bench_sync"};
  app.add_option("--takes", takes, "takes to record")->capture_default_str();
  app.add_option("--seconds", seconds, "length of each take")->capture_default_str();
  app.add_flag("--calm", calm, "the calm simulated studio (no outliers, latency-only jitter) for comparison");
  app.add_option("--root", root, "bundle folder (default: a temporary one, removed)");
  CLI11_PARSE(app, argc, argv);
  const bool keep = !root.empty();
  if (root.empty()) {
    root = (std::filesystem::temp_directory_path() / "duet-bench-sync").string();
    std::filesystem::remove_all(root);
  }

  duet::StudioConfig config = calm ? duet::CalmStudioConfig() : duet::DefaultStudioConfig();
  config.root = root;
  duet::FamilyStates families;
  auto built = duet::BuildStudio(config, duet::SystemClock::Get(), &families);
  const std::shared_ptr<duet::sim::SimWorld> world = duet::sim::WorldIn(families);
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

  const duet::sim::SimSettings& sim = duet::sim::SettingsIn(config.families);
  const auto& rig = config.actors[0];
  const duet::sim::RigLies& lies = sim.actors[0];
  const duet::sim::Hostility& hostile = sim.world.hostility;
  std::printf("%s simulated studio: house 30 fps %+.0f ppm, color %s fps, depth %s fps, mocap %s Hz, audio 48 kHz %+.0f / %+.0f ppm\n",
              calm ? "calm" : "hostile", sim.world.house.drift_ppm, rig.color.rate.ToString().c_str(),
              rig.depth.rate.ToString().c_str(), config.mocap_rate.ToString().c_str(), sim.actors[0].audio_drift_ppm,
              sim.actors[1].audio_drift_ppm);
  std::printf("timestamps: %s jitter (frames %.2f ms, house %.2f ms, audio %.2f ms, mocap %.2f ms), latency frames %.1f ms, mocap %.1f ms,\n"
              "            outliers %.1f %% late 5-30 ms and %.1f %% early 1-3 ms, counter restarts every ~%.0f s%s\n\n",
              hostile.two_sided ? "two-sided" : "latency-only", lies.frame_jitter_ms, sim.world.house.jitter_ms,
              lies.audio_jitter_ms, sim.mocap.packet_jitter_ms, lies.frame_latency_ms, sim.mocap.latency_ms,
              100 * hostile.outlier_rate, 100 * hostile.early_rate, hostile.counter_jump_s,
              hostile.counter_jump_s > 0 ? "" : " (never)");
  std::printf("%-5s %-12s %-14s %-12s %-14s %-16s %-20s %-9s %s\n", "take", "start", "frame streams", "worst frame",
              "worst audio", "count - truth", "export clap", "done (s)", "verify");
  int exact_streams = 0, total_streams = 0, verified = 0;
  int64_t worst_frame = 0, jumps = 0, outliers = 0;
  double worst_audio = 0, worst_count = 0, worst_clap = 0, worst_cut = 0;
  uint64_t bytes = 0;
  const int64_t frames = std::llround(seconds * 30);
  std::vector<std::string> problems;
  for (int i = 0; i < takes; ++i) {
    if (!studio.Arm({.slate = "bench"}).ok()) return 1;
    // Start on a multiple of 120 house frames: the sim's clap lands 15 frames later.
    const double now = *studio.house().FrameAt(duet::SystemClock::Get()->Now());
    int64_t start = static_cast<int64_t>(std::ceil(now + 15));
    start += ((0 - start) % 120 + 120) % 120;
    const duet::FrameRate house = config.house_rate;
    auto label = duet::Timecode::FromFrames(start, house)->ToString();
    auto t = studio.StartTake(label, 0);
    if (!t.ok() || !studio.StopTake({.at_label = duet::Timecode::FromFrames(start + frames, house)->ToString()}).ok()) {
      std::fprintf(stderr, "take %d: %s\n", i, std::string(t.status().message()).c_str());
      return 1;
    }
    auto stop_ns = studio.house().MonoOfFrame(static_cast<double>(start + frames));
    auto done = studio.WaitForTake(t->id, 600000).value();
    const double finalize_s = (static_cast<double>(duet::SystemClock::Get()->Now()) - *stop_ns) / 1e9;
    auto m = duet::ReadManifest(done.path).value();
    int exact = 0, n = 0;
    int64_t take_frame = 0;
    double take_audio = 0, take_count = 0;
    // True seconds of the take and of the clap after its start.
    const double t_start = world->TrueTimeOfHouseFrame(static_cast<double>(start));
    const double take_ns = world->TrueTimeOfHouseFrame(static_cast<double>(start + frames)) - t_start;
    const double clap_ns = world->TrueTimeOfHouseFrame(static_cast<double>(start + 15)) - t_start;
    for (const auto& s : m.streams) {
      const std::string path = done.path + "/" + s.file;
      bytes += std::filesystem::file_size(path);
      jumps += s.counter_jumps;
      outliers += s.clock_fit.outliers;
      if (s.kind == "audio") {
        const double device_rate = 48000 * (1 + sim.actors[static_cast<size_t>(ActorIndex(config, s.actor))].audio_drift_ppm * 1e-6);
        take_count = std::max(take_count, std::abs(static_cast<double>(s.count) - take_ns * 1e-9 * device_rate));
        auto samples = duet::ReadWavSamples(path, nullptr);
        const auto clock = world->AudioClockOf(ActorIndex(config, s.actor));
        if (!samples.ok() || !clock) return 1;
        // The clap sits on the device sample nearest its true time; the file's first sample
        // should be the device sample nearest the start frame's true time.
        const int64_t truth = clock->SampleAt(t_start + clap_ns) - clock->SampleAt(t_start);
        const int64_t found = PeakIndex(*samples, truth - 2000, truth + 2000);
        take_audio = std::max(take_audio, std::abs(static_cast<double>(found - truth)));
        // Where the recorder cut, against the start frame's true (fractional) device sample:
        // within 0.5 is the nearest sample.
        const double x_true = static_cast<double>(clock->counter_start) + (t_start - clock->epoch_ns) / clock->ns_per_sample;
        worst_cut = std::max(worst_cut, std::abs(static_cast<double>(s.first_device_index) - x_true));
        continue;
      }
      ++n;
      const StreamCheck c = CheckFrameStream(done.path, s, config, *world, start, start + frames);
      take_frame = std::max(take_frame, c.worst_offset);
      if (c.exact && s.first_frame_timecode == label) {
        ++exact;
      } else {
        problems.push_back("take " + std::to_string(i + 1) + " " + s.name + ": " + c.problem);
      }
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
    worst_frame = std::max(worst_frame, take_frame);
    worst_audio = std::max(worst_audio, take_audio);
    worst_count = std::max(worst_count, take_count);
    char frame_col[32], wf[32], wa[32], cnt[32];
    std::snprintf(frame_col, sizeof frame_col, "%d/%d exact", exact, n);
    std::snprintf(wf, sizeof wf, "%lld", static_cast<long long>(take_frame));
    std::snprintf(wa, sizeof wa, "%.0f", take_audio);
    std::snprintf(cnt, sizeof cnt, "max %.1f", take_count);
    std::printf("%-5d %-12s %-14s %-12s %-14s %-16s %-20s %-9.2f %s\n", i + 1, label.c_str(), frame_col, wf, wa, cnt,
                claps.c_str(), finalize_s, ok ? "ok" : "FAILED");
  }
  for (const std::string& p : problems) std::printf("  %s\n", p.c_str());
  std::printf("\nframe streams exact by their content (every slot once, holding the sim's frame for it): %d/%d (%.0f %%)\n",
              exact_streams, total_streams, 100.0 * exact_streams / std::max(1, total_streams));
  std::printf("worst frame offset: %lld frames; counter jumps renumbered: %lld; timestamps rejected as outliers: %lld\n",
              static_cast<long long>(worst_frame), static_cast<long long>(jumps), static_cast<long long>(outliers));
  std::printf("worst audio offset (slate clap in each BWF against where it belongs): %.0f samples\n", worst_audio);
  std::printf("audio cut (first sample's device index, take.json) against the start frame's true device position: worst %.2f samples\n", worst_cut);
  std::printf("audio sample count against the device's true drift: worst %.1f samples\n", worst_count);
  std::printf("slate clap in export/ against its true house time: worst %.0f samples at 48 kHz\n", worst_clap);
  std::printf("bundles verified: %d/%d; data written %.1f MB/s of take\n", verified, takes,
              static_cast<double>(bytes) / 1e6 / (seconds * takes));
  studio.Shutdown();
  if (!keep) std::filesystem::remove_all(root);
  return exact_streams == total_streams && verified == takes && worst_audio <= 1.0 ? 0 : 1;
}
