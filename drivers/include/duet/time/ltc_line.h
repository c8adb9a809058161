#pragma once
// Timecode labels and the line from LTC frames to sample positions: what a decoded LTC frame says
// (its label, where its bits lay in the stream), the house frame a label names, and the fitted
// line of house frame -> sample that the house LTC reader and a microphone interface's LTC input
// are cut on. Pure: no I/O (the libltc decoder that produces the readings is
// duet/drivers/timecode_parsers.h).

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"
#include "duet/time/timeline.h"

namespace duet {

// A timecode label as a device sent it.
struct TimecodeFields {
  int hours = 0, minutes = 0, seconds = 0, frames = 0;
  bool drop_frame = false;
  std::string ToString() const;  // "hh:mm:ss:ff", ";" before the frames when drop_frame
  friend bool operator==(const TimecodeFields&, const TimecodeFields&) = default;
};

// The frame count of `fields` at `house`. INVALID_ARGUMENT for fields out of range, a label that
// drop-frame counting skips, or a drop-frame flag that disagrees with the house rate.
absl::StatusOr<int64_t> HouseFrameOf(const TimecodeFields& fields, const FrameRate& house);
TimecodeFields FieldsOf(const Timecode& tc);

struct LtcDate {
  int year = 0, month = 0, day = 0;  // year 2000 + two digits
  std::string timezone;              // "+HHMM"
};

struct LtcReading {
  TimecodeFields fields;
  // Sample positions (in the caller's stream numbering) of the frame's first and last bit. The
  // first bit of a frame marks the start of the video frame it labels (SMPTE 12M at 1125/60;
  // duet uses that convention at every rate, see docs/backend-ltc.md).
  int64_t first_sample = 0;
  int64_t last_sample = 0;
  // The first bit's leading edge, between samples: where the signal crosses the middle of its
  // swing nearest libltc's first_sample. libltc counts whole samples from its own bit tracker,
  // which leaves its first_sample up to two samples off and, over many frames, about half a
  // sample early or late depending on the rate (LtcRoundTripTest). The line fits this instead.
  // Nullopt where no edge was found (first_sample then stands in: Position()).
  std::optional<double> first_edge;
  double Position() const { return first_edge.value_or(static_cast<double>(first_sample)); }
  bool reverse = false;         // played backwards (a shuttling deck)
  uint32_t user_bits = 0;
  std::optional<LtcDate> date;  // when the binary group flags say the user bits carry one
  double volume_dbfs = 0;
};

// LTC frames -> a fitted line house frame -> sample position. libltc's first_sample jitters by
// about ten samples; the line over many frames is as exact as the interface's sample clock.
// Readings whose label is off the line (a misdecode, a spoofed frame) are outliers; a run of
// agreeing ones is a jump (re-jammed generator); midnight is unwrapped so the house frame count
// keeps rising through 23:59:59 -> 00:00:00. Thread-compatible.
struct LtcLineStats {
  int64_t frames = 0;
  int64_t bad_labels = 0;   // fields out of range, or DF flag against the house rate
  int64_t reverse = 0;
  int64_t skipped = 0;      // the first frame after each (re)lock
  int64_t outliers = 0;
  int64_t discontinuities = 0;
};

class LtcFrameLine {
 public:
  LtcFrameLine(int sample_rate, FrameRate house, double window_s = 60);
  // The house frame the reading labels (unwrapped) when it is on the line; nullopt otherwise.
  std::optional<int64_t> Add(const LtcReading& r);
  // Fitted sample position of the first bit of house frame `frame`; nullopt before a fit.
  std::optional<double> SampleOf(int64_t frame) const;
  bool valid() const;
  // The signal was lost: relock from scratch (dropping the first frame again).
  void Reset();
  // The signal paused (a cable pulled and put back): keep the line, drop the first frame after.
  void Resume();
  LtcLineStats stats() const;
  const std::string& last_error() const { return last_error_; }

 private:
  // The line is fitted on first_edge in 1/64 of a sample (the tracker's points are integers).
  static constexpr double kSubsamples = 64;
  static TimelineOptions Options(double samples_per_frame, const FrameRate& house, double window_s);
  FrameRate house_;
  double samples_per_frame_;
  TimelineTracker line_;
  int64_t day_offset_ = 0;
  std::optional<int64_t> last_frame_;
  LtcLineStats stats_;
  std::string last_error_;
};

// The time of a sample position from the last few periods' timestamps: each period's timestamp
// carried to the position at the nominal rate, the earliest kept. Read-time timestamps are late
// by a varying latency; a frame timed by the one period it was decoded in inherits that period's,
// so the house clock's lower envelope over 30 frames a second would rest on fewer on-time points
// than a microphone's over every period (on jackd's dummy driver that put the house line 100-190
// us later than the microphones'; docs/backend-timecode.md). Over four 10 ms periods, a clock
// 100 ppm off the nominal rate moves the result by under 0.2 samples. Thread-compatible.
class RecentPeriodTimes {
 public:
  explicit RecentPeriodTimes(int sample_rate, size_t periods = 4);
  void Add(int64_t first_sample, int64_t timestamp_ns);
  void Reset() { periods_.clear(); }
  // Nullopt before the first period.
  std::optional<int64_t> TimeOf(double sample) const;

 private:
  double ns_per_sample_;
  size_t keep_;
  std::deque<std::pair<int64_t, int64_t>> periods_;  // (first sample, timestamp), oldest first
};

}  // namespace duet
