// take.json: what recovery and verify read back. Accepted manifests write back to JSON that
// reads the same way.
#include <cstdlib>

#include "daemon/core/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto m = duet::ManifestFromJson(std::string(reinterpret_cast<const char*>(data), size));
  if (!m.ok()) return 0;
  auto again = duet::ManifestFromJson(duet::ManifestToJson(*m));
  if (!again.ok() || again->streams.size() != m->streams.size()) std::abort();
  return 0;
}
