// Vicon capture triggers (CaptureStart/CaptureStop XML over UDP).
#include "duet/drivers/vicon_trigger.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto t = duet::ParseViconTrigger(std::string_view(reinterpret_cast<const char*>(data), size));
  if (t.ok()) (void)duet::FormatViconTrigger(*t);
  return 0;
}
