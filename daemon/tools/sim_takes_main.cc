// duet_sim_takes: records N training takes on the simulated studio, each with its own random
// script (who sits, walks or stands when; the dialogue's turn length), into a Duet root folder
// whose bundles carry the InterAct layout in export/. Usage:
//   duet_sim_takes --takes N --seconds S --out DIR [--seed K] [--depth-width W]

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <thread>

#include "CLI/CLI.hpp"
#include "daemon/config.h"
#include "sim/sim_backends.h"
#include "daemon/core/verify.h"
#include "duet/base/log_to_stderr.h"

int main(int argc, char** argv) {
  duet::LogToStderr();
  int takes = 4;
  double seconds = 20;
  std::string out;
  uint32_t seed = 1;
  CLI::App app{"duet_sim_takes - record simulated two-person takes for training"};
  app.add_option("--takes", takes, "how many takes")->capture_default_str();
  app.add_option("--seconds", seconds, "length of each take")->capture_default_str();
  app.add_option("--out", out, "root folder for the bundles")->required();
  app.add_option("--seed", seed, "seed of the scripts and the simulation")->capture_default_str();
  int depth_width = 64;
  app.add_option("--depth-width", depth_width,
                 "head-rig depth width (4:3); training reads export/, so small depth frames save disk")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (takes < 1 || seconds < 1) {
    std::fprintf(stderr, "duet_sim_takes: --takes and --seconds must be positive\n");
    return 2;
  }
  duet::StudioConfig config = duet::DefaultStudioConfig();
  config.root = out;
  duet::sim::SimSettings& sim = duet::sim::SettingsIn(config.families);
  sim.world.seed = seed;
  if (depth_width < 4 || depth_width % 4 != 0) {
    std::fprintf(stderr, "duet_sim_takes: --depth-width must be a positive multiple of 4\n");
    return 2;
  }
  for (duet::ActorConfig& actor : config.actors) {
    actor.depth.width = depth_width;
    actor.depth.height = depth_width * 3 / 4;
  }
  std::mt19937 rng(seed);
  sim.world.turn_seconds = std::uniform_real_distribution<double>(2.0, 5.0)(rng);
  duet::FamilyStates families;
  auto built = duet::BuildStudio(config, duet::SystemClock::Get(), &families);
  const std::shared_ptr<duet::sim::SimWorld> world = duet::sim::WorldIn(families);
  absl::Status started = built.ok() ? (*built)->Start() : built.status();
  if (!started.ok()) {
    std::fprintf(stderr, "duet_sim_takes: cannot start the simulated studio: %s\n",
                 std::string(started.message()).c_str());
    return 1;
  }
  duet::Studio& studio = **built;
  if (!studio.WaitForLock(5000).ok()) {
    std::fprintf(stderr, "house timecode did not lock\n");
    return 1;
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const double fps = config.house_rate.fps();
  int failures = 0;
  for (int i = 0; i < takes; ++i) {
    auto armed = studio.Arm({.slate = "sim", .scenario = {{"source", "duet_sim_takes"}, {"seed", std::to_string(seed)}}});
    auto take = armed.ok() ? studio.StartTake(std::nullopt, 300) : armed;
    if (!take.ok()) {
      std::fprintf(stderr, "duet_sim_takes: %s\n", std::string(take.status().message()).c_str());
      return 1;
    }
    // Each actor gets one scripted action somewhere in the take (or none).
    const int64_t start = *take->start_frame, frames = std::llround(seconds * fps);
    std::uniform_int_distribution<int> pick(0, 2);
    std::uniform_real_distribution<double> frac(0.1, 0.6);
    std::string script;
    for (int a = 0; a < 2; ++a) {
      const int kind = pick(rng);
      if (kind == 0) continue;
      const int64_t from = start + std::llround(frac(rng) * static_cast<double>(frames));
      const int64_t to = from + std::llround(frac(rng) * static_cast<double>(frames) * 0.6);
      world->ScheduleAction(a, kind == 1 ? duet::sim::SimWorld::Action::kSit : duet::sim::SimWorld::Action::kWalk,
                            world->TrueTimeOfHouseFrame(static_cast<double>(from)),
                            world->TrueTimeOfHouseFrame(static_cast<double>(to)));
      script += std::string(a == 0 ? " A " : " B ") + (kind == 1 ? "sits" : "walks") + " frames " +
                std::to_string(from - start) + "-" + std::to_string(to - start);
    }
    if (!studio.StopTake({.after_seconds = seconds}).ok()) return 1;
    auto done = studio.WaitForTake(take->id, 600000).value();
    const bool ok = done.state == duet::TakeState::kComplete && duet::VerifyBundle(done.path).value().ok;
    failures += !ok;
    std::printf("%s  %s%s\n", done.path.c_str(), ok ? "verified" : "FAILED", script.c_str());
    std::fflush(stdout);
  }
  studio.Shutdown();
  return failures == 0 ? 0 : 1;
}
