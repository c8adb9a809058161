#pragma once
// The simulated studio as backends of the registry: house "sim" (the in-process timecode
// generator) and mics "sim" (carried by the simulated head rig). BackendContext::shared holds
// the SimWorld.

#include "duet/drivers/registry.h"

namespace duet::sim {

void RegisterSimBackends(BackendRegistry* registry);

}  // namespace duet::sim
