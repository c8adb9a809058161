// Live Link Face's realtime UDP packets, and the face weights taken from them.
#include <cstdlib>

#include "duet/drivers/livelink.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto p = duet::ParseLiveLinkPacket(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!p.ok()) return 0;
  (void)duet::FaceWeightsFromLiveLink(p->values);
  auto again = duet::ParseLiveLinkPacket(duet::EncodeLiveLinkPacket(*p));
  if (!again.ok() || again->values.size() != p->values.size()) std::abort();
  return 0;
}
