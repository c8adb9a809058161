// BVH text: parsed or refused; what parses writes back to BVH that parses to the same shape.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "duet/motion/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto bvh = duet::motion::ParseBvh(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!bvh.ok()) return 0;
  const std::string written = duet::motion::WriteBvh(*bvh);
  auto again = duet::motion::ParseBvh(written);
  if (!again.ok() || again->skeleton.joints.size() != bvh->skeleton.joints.size() ||
      again->frames.size() != bvh->frames.size()) {
    std::fprintf(stderr, "round trip: %s (%zu joints, %zu frames; read back %zu, %zu)\n",
                 again.ok() ? "a different shape" : std::string(again.status().message()).c_str(),
                 bvh->skeleton.joints.size(), bvh->frames.size(), again.ok() ? again->skeleton.joints.size() : 0,
                 again.ok() ? again->frames.size() : 0);
    std::abort();
  }
  return 0;
}
