// BVH text: parsed or refused; what parses writes back to BVH that parses to the same shape.
#include <cstdlib>

#include "generator/motion/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto bvh = duet::motion::ParseBvh(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!bvh.ok()) return 0;
  auto again = duet::motion::ParseBvh(duet::motion::WriteBvh(*bvh));
  if (!again.ok() || again->skeleton.joints.size() != bvh->skeleton.joints.size() ||
      again->frames.size() != bvh->frames.size()) {
    std::abort();
  }
  return 0;
}
