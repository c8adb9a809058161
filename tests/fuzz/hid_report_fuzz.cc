// HID timecode reports, against a report layout taken from the input too (any offsets).
#include "duet/drivers/timecode_parsers.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  duet::fuzz::Reader r(data, size);
  duet::HidReportLayout layout;
  layout.report_id = r.Byte() % 4;
  layout.hours = r.Byte() % 70;
  layout.minutes = r.Byte() % 70;
  layout.seconds = r.Byte() % 70;
  layout.frames = r.Byte() % 70;
  layout.flags = r.Byte() % 70;
  duet::HidStats stats;
  const std::string_view report = r.Rest();
  (void)duet::ParseHidTimecodeReport(layout, reinterpret_cast<const uint8_t*>(report.data()), report.size(), &stats);
  return 0;
}
