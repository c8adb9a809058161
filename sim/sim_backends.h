#pragma once
// The simulated studio as backends of the registry: house "sim" (the in-process timecode
// generator), video "sim" (the head rig: color, depth, face, and the microphones when mics is
// "sim" too), mics "sim" (carried by that rig) and mocap "sim" (a simulated Tracker sending the
// Object Stream to the real Vicon receiver on loopback). BackendContext::shared holds a
// SimStudio.

#include <memory>
#include <vector>

#include "duet/drivers/registry.h"
#include "sim/sim.h"

namespace duet::sim {

// The state every sim backend of one studio shares: the ground truth and each simulated
// device's parsed settings.
struct SimStudio {
  std::shared_ptr<SimWorld> world;
  std::vector<RigConfig> rigs;  // per actor, in config order
  MocapConfig mocap;
};

void RegisterSimBackends(BackendRegistry* registry);

}  // namespace duet::sim
