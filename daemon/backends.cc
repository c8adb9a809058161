// The composition root of device backends: every backend duetd knows, registered once.

#include "daemon/backends.h"

#include "sim/sim_backends.h"

namespace duet {

const BackendRegistry& StudioBackends() {
  static const BackendRegistry* registry = [] {
    auto* r = new BackendRegistry;
    sim::RegisterSimBackends(r);
    RegisterHardwareBackends(r);
    return r;
  }();
  return *registry;
}

}  // namespace duet
