#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/time/ltc_line.h"

namespace duet {

std::string TimecodeFields::ToString() const {
  return absl::StrFormat("%02d:%02d:%02d%c%02d", hours, minutes, seconds, drop_frame ? ';' : ':',
                         frames);
}

absl::StatusOr<int64_t> HouseFrameOf(const TimecodeFields& fields, const FrameRate& house) {
  if (fields.drop_frame != house.drop_frame()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "timecode ", fields.ToString(), " is ", fields.drop_frame ? "drop-frame" : "non-drop-frame",
        " but the house rate is ", house.ToString()));
  }
  absl::StatusOr<Timecode> tc =
      Timecode::FromFields(fields.hours, fields.minutes, fields.seconds, fields.frames, house);
  if (!tc.ok()) return tc.status();
  return tc->frames();
}

TimecodeFields FieldsOf(const Timecode& tc) {
  const std::string label = tc.ToString();  // hh:mm:ss:ff
  TimecodeFields f;
  f.hours = (label[0] - '0') * 10 + (label[1] - '0');
  f.minutes = (label[3] - '0') * 10 + (label[4] - '0');
  f.seconds = (label[6] - '0') * 10 + (label[7] - '0');
  f.frames = (label[9] - '0') * 10 + (label[10] - '0');
  f.drop_frame = tc.rate().drop_frame();
  return f;
}

}  // namespace duet
