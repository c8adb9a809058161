#pragma once
// Every device backend duetd knows (sim and hardware), registered once; thread-safe to read.

#include "duet/drivers/registry.h"

namespace duet {

const BackendRegistry& StudioBackends();

}  // namespace duet
