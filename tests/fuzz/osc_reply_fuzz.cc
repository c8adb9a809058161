// OSC replies from Live Link Face, decoded by liblo and read by Duet.
#include "duet/drivers/livelink.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)duet::DecodeOscReply(data, size);
  return 0;
}
