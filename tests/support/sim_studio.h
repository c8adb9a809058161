#pragma once
// A simulated studio started for a test, locked to house timecode before the test body runs.

#include <chrono>
#include <memory>
#include <thread>

#include "daemon/config.h"

namespace duet::testing {

// Started, locked, with `history_s` of clock-fit history; null if any of that failed. `world`
// receives the simulation's ground truth when given.
inline std::unique_ptr<Studio> StartLockedStudio(StudioConfig config, double history_s = 1.0,
                                                 std::shared_ptr<sim::SimWorld>* world = nullptr) {
  auto studio = BuildStudio(config, SystemClock::Get(), world);
  if (!studio.ok() || !(*studio)->Start().ok() || !(*studio)->WaitForLock(5000).ok()) return nullptr;
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(history_s * 1000)));
  return std::move(*studio);
}

// A small studio that keeps test takes light: small pictures, same timing model.
inline StudioConfig SmallStudioConfig(const std::string& root) {
  StudioConfig c = DefaultStudioConfig();
  c.root = root;
  for (auto& r : c.rigs) {
    r.color_width = 512;
    r.color_height = 64;
    r.depth_width = 64;
    r.depth_height = 48;
  }
  return c;
}

}  // namespace duet::testing
