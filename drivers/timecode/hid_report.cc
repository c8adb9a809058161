#include <algorithm>

#include "absl/strings/str_cat.h"
#include "duet/drivers/timecode_parsers.h"

namespace duet {

int HidReportLayout::min_length() const {
  return 1 + std::max({hours, minutes, seconds, frames, flags, report_id != 0 ? 0 : -1});
}

absl::StatusOr<HidReading> ParseHidTimecodeReport(const HidReportLayout& layout,
                                                  const uint8_t* report, size_t n,
                                                  HidStats* stats) {
  ++stats->reports;
  if (n < static_cast<size_t>(layout.min_length())) {
    ++stats->wrong_length;
    return absl::InvalidArgumentError(
        absl::StrCat("HID report of ", n, " bytes, the layout needs ", layout.min_length()));
  }
  if (layout.report_id != 0 && report[0] != layout.report_id) {
    ++stats->wrong_id;
    return absl::InvalidArgumentError(
        absl::StrCat("HID report id ", report[0], ", expected ", layout.report_id));
  }
  HidReading r;
  r.fields.hours = report[layout.hours];
  r.fields.minutes = report[layout.minutes];
  r.fields.seconds = report[layout.seconds];
  r.fields.frames = report[layout.frames];
  const uint8_t flags = report[layout.flags];
  r.fields.drop_frame = (flags & 1) != 0;
  r.generator_locked = (flags & 2) != 0;
  // The widest rate a generator sends is 30 labels a second (60 fps runs LTC at 30).
  if (r.fields.hours > 23 || r.fields.minutes > 59 || r.fields.seconds > 59 || r.fields.frames > 59) {
    ++stats->malformed;
    return absl::InvalidArgumentError(absl::StrCat("HID timecode out of range: ", r.fields.ToString()));
  }
  return r;
}

}  // namespace duet
