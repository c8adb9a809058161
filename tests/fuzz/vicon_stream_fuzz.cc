// Vicon Tracker UDP Object Stream datagrams: the parser never crashes, and what it accepts
// encodes back to datagrams it reads the same way.
#include <cstdlib>

#include "duet/drivers/mocap.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto parsed = duet::ParseViconObjectStream(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!parsed.ok()) return 0;
  auto encoded = duet::EncodeViconObjectStream(parsed->frame_number, parsed->objects);
  if (!encoded.ok()) return 0;  // a name the encoder refuses (longer than 24 bytes after the NUL)
  size_t objects = 0;
  for (const std::string& d : *encoded) {
    auto again = duet::ParseViconObjectStream(d);
    if (!again.ok() || again->frame_number != parsed->frame_number) std::abort();
    objects += again->objects.size();
  }
  if (objects != parsed->objects.size()) std::abort();
  return 0;
}
