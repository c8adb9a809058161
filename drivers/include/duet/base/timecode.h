#pragma once
// SMPTE 12M timecode as a value: a frame count since midnight at an exact rational rate, with a
// drop-frame flag. Labels ("hh:mm:ss:ff", ";" before the frames when drop-frame) are derived.
// Never convert to seconds through the label: go through the frame count and the exact rate.

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace duet {

// An exact frame rate, e.g. 30000/1001 with drop_frame for 29.97 DF. Value type.
class FrameRate {
 public:
  constexpr FrameRate() : num_(30), den_(1), drop_frame_(false) {}

  // Accepts "23.976", "24", "25", "29.97", "29.97df", "29.97ndf", "30", "50", "59.94",
  // "59.94df", "60", and "num/den" forms such as "30000/1001". INVALID_ARGUMENT otherwise,
  // including drop-frame on a rate where SMPTE 12M does not define it.
  static absl::StatusOr<FrameRate> Parse(std::string_view text);
  static absl::StatusOr<FrameRate> Make(int64_t num, int64_t den, bool drop_frame);

  int64_t num() const { return num_; }
  int64_t den() const { return den_; }
  bool drop_frame() const { return drop_frame_; }
  // Frames counted per labelled second: 24, 25, 30, 50 or 60.
  int nominal() const { return static_cast<int>((num_ + den_ - 1) / den_); }
  // Frame numbers skipped at the start of each non-tenth minute: 0, 2 (29.97) or 4 (59.94).
  int dropped_per_minute() const { return drop_frame_ ? nominal() / 15 : 0; }
  double fps() const { return static_cast<double>(num_) / static_cast<double>(den_); }
  int64_t frames_per_day() const;
  std::string ToString() const;  // "29.97df", "30", "24000/1001"

  // Nanoseconds from frame 0 to `frames` (exact rational, rounded to nearest ns).
  int64_t FramesToNs(int64_t frames) const;
  // Fractional frame position of a nanosecond offset.
  double NsToFrames(double ns) const;

  friend bool operator==(const FrameRate&, const FrameRate&) = default;

 private:
  constexpr FrameRate(int64_t num, int64_t den, bool df) : num_(num), den_(den), drop_frame_(df) {}
  int64_t num_;
  int64_t den_;
  bool drop_frame_;
};

class Timecode {
 public:
  Timecode() = default;
  // INVALID_ARGUMENT when frames is negative or not before midnight.
  static absl::StatusOr<Timecode> FromFrames(int64_t frames, FrameRate rate);
  // The time of day of a continuous house frame count, which runs on past midnight (a take
  // from 23:59:58:00 to 00:00:02:00 stops on frame frames_per_day() + 60).
  static Timecode OfFrameCount(int64_t frames, FrameRate rate);
  // The frame count nearest `near` whose time of day is `label` (frames since midnight): a label
  // given just before midnight for just after it means the next day.
  static int64_t NearestFrameCount(int64_t label, double near, FrameRate rate);
  // Parses "hh:mm:ss:ff" (or "hh:mm:ss;ff" / "hh:mm:ss.ff" for drop-frame). Rejects out-of-range
  // fields ("25:61:00:00") and labels that drop-frame counting skips ("00:01:00;00").
  static absl::StatusOr<Timecode> Parse(std::string_view label, FrameRate rate);
  // The same checks on separate fields (what LTC, MTC and HID timecode carry).
  static absl::StatusOr<Timecode> FromFields(int hours, int minutes, int seconds, int frames,
                                             FrameRate rate);

  int64_t frames() const { return frames_; }
  const FrameRate& rate() const { return rate_; }
  std::string ToString() const;
  // Nanoseconds since midnight (exact through the frame count).
  int64_t ns_since_midnight() const { return rate_.FramesToNs(frames_); }
  // Samples since midnight at `sample_rate` (the BWF TimeReference), exact and floored.
  int64_t SamplesSinceMidnight(int64_t sample_rate) const;
  // Wraps at midnight, as timecode does.
  Timecode AddFrames(int64_t delta) const;

  friend bool operator==(const Timecode&, const Timecode&) = default;

 private:
  Timecode(int64_t frames, FrameRate rate) : frames_(frames), rate_(rate) {}
  int64_t frames_ = 0;
  FrameRate rate_;
};

}  // namespace duet
