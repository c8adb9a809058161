// duetd's config file: anything is parsed or refused with a reason, never a crash (a rate of
// "60/0", a negative size, a key of the wrong type...).
#include "daemon/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)duet::ParseStudioConfig(std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
