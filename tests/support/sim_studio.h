#pragma once
// A simulated studio started for a test, locked to house timecode before the test body runs.

#include <chrono>
#include <memory>
#include <thread>

#include "daemon/config.h"
#include "sim/sim_backends.h"

namespace duet::testing {

// Started, locked, with `history_s` of clock-fit history; null if any of that failed. `world`
// receives the simulation's ground truth when given.
inline std::unique_ptr<Studio> StartLockedStudio(StudioConfig config, double history_s = 1.0,
                                                 std::shared_ptr<sim::SimWorld>* world = nullptr) {
  FamilyStates families;
  auto studio = BuildStudio(config, SystemClock::Get(), &families);
  if (world != nullptr) *world = sim::WorldIn(families);
  if (!studio.ok() || !(*studio)->Start().ok() || !(*studio)->WaitForLock(5000).ok()) return nullptr;
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(history_s * 1000)));
  return std::move(*studio);
}

// A small studio that keeps test takes light: small pictures, same timing model. `json` is the
// config file it starts from (the defaults when empty); aborts if it does not parse.
inline StudioConfig SmallStudioConfig(const std::string& root, const std::string& json = "{}") {
  StudioConfig c = ParseStudioConfig(json).value();
  c.root = root;
  for (ActorConfig& a : c.actors) {
    a.color.width = 512;
    a.color.height = 64;
    a.depth.width = 64;
    a.depth.height = 48;
  }
  return c;
}

}  // namespace duet::testing
