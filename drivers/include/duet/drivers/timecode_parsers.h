#pragma once
// Decoders of the three ways a timecode generator talks to a computer: LTC audio (libltc), MIDI
// timecode bytes (ALSA rawmidi) and HID reports (hidapi). Each turns raw input into timecode
// readings with the position they belong to; none does I/O or reads a clock, so each is tested
// on golden input. The backends in drivers/timecode/ own the devices and feed these.

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/base/clock_fit.h"
#include "duet/base/timecode.h"
#include "duet/base/timeline.h"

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

// ---------------------------------------------------------------------------------------------
// LTC (SMPTE 12M linear timecode) decoded by libltc from one mono channel.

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
  bool reverse = false;         // played backwards (a shuttling deck)
  uint32_t user_bits = 0;
  std::optional<LtcDate> date;  // when the binary group flags say the user bits carry one
  double volume_dbfs = 0;
};

// Thread-compatible. Owns a libltc decoder.
class LtcDecoder {
 public:
  // `fps` seeds libltc's bit-rate tracker (apv = sample_rate / fps); it adapts afterwards.
  LtcDecoder(int sample_rate, double fps);
  ~LtcDecoder();
  LtcDecoder(const LtcDecoder&) = delete;
  LtcDecoder& operator=(const LtcDecoder&) = delete;

  // Feeds `n` samples in [-1, 1]; `position` is the stream index of samples[0]. Returns the
  // frames completed by these samples, in order.
  std::vector<LtcReading> Write(const float* samples, size_t n, int64_t position);
  int sample_rate() const { return sample_rate_; }

 private:
  static constexpr int kQueue = 64;           // frames libltc holds between reads
  static constexpr size_t kChunk = 16384;     // samples per write: under 64 frames at any rate
  void Drain(std::vector<LtcReading>* out);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  int sample_rate_;
  double fps_;
};

// LTC on one channel of an interleaved 32-bit capture (the LTC input's own card, or a spare input
// of the microphones' interface): that channel decoded by libltc, and the one rule every LTC
// reader uses for a lost signal, no frame for ten frames' worth of samples. Thread-compatible.
class LtcChannelDecoder {
 public:
  LtcChannelDecoder(int sample_rate, double fps, int channel);

  struct Period {
    std::vector<LtcReading> readings;  // the frames these samples completed, in order
    bool lost = false;                 // true once: the period ten frames past the last frame heard
  };
  // `frames` interleaved frames of `channels` channels; `first` is the stream index of the first.
  Period Feed(const int32_t* interleaved, int64_t frames, int channels, int64_t first);
  // A new PCM: decoding starts afresh and nothing has been heard yet.
  void Reset();
  int channel() const { return channel_; }

 private:
  int sample_rate_;
  double fps_;
  int channel_;
  std::unique_ptr<LtcDecoder> decoder_;
  std::vector<float> mono_;
  int64_t last_heard_ = 0;  // the last bit of the last frame heard
  bool heard_ = false;      // a frame since the last loss or reset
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

// Encodes LTC with libltc (duet ltc-gen, LTC output to jam devices, tests).
class LtcEncoder {
 public:
  // `sample_rate` may be fractional: a generator whose clock runs off the interface's.
  LtcEncoder(double sample_rate, FrameRate rate, double volume_dbfs = -18);
  ~LtcEncoder();
  LtcEncoder(const LtcEncoder&) = delete;
  LtcEncoder& operator=(const LtcEncoder&) = delete;
  // The next frame to encode (frames since midnight at the rate). INVALID_ARGUMENT outside a day.
  absl::Status SetFrame(int64_t frame);
  void SetUserBits(uint32_t bits);
  // Appends the current frame's samples in [-1, 1] and advances to the next frame (wrapping at
  // midnight).
  void EncodeFrame(std::vector<float>* out);
  int64_t frame() const { return frame_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  FrameRate rate_;
  int64_t frame_ = 0;
};

// Where LTC output frames go so that their boundaries land on house frame starts. The playback
// side is observed as (sample, monotonic time) readings (samples written minus the PCM's delay
// plays now); the house side is the core's map house frame -> monotonic ns. For each frame the
// planner says which label to write and how many samples of hold come first: 0 while the output
// keeps pace, +-1 to pull it back onto the house clock once it is 3 samples off (the sound
// card's clock drifts against the generator's), or a re-jam when the house clock moved by more
// than half a frame.
// Pure: no I/O, no clock reads. Thread-compatible.
struct LtcOutputPlan {
  int64_t frame = 0;       // the label to encode next (frames since midnight at the house rate)
  int64_t hold = 0;        // samples to insert (> 0) or drop from the previous frame (< 0) first
  bool rejam = false;      // the label does not follow the last one
};

struct LtcOutputStats {
  int64_t frames = 0;
  int64_t nudges = 0;      // one-or-two-sample corrections
  int64_t rejams = 0;
  double last_error_samples = 0;  // where the next boundary fell against the house clock
};

class LtcOutputPlanner {
 public:
  LtcOutputPlanner(int sample_rate, FrameRate house, double window_s = 30);
  // The sample `written - delay` is being played at `now_ns`.
  void ObservePlayback(int64_t written, int64_t delay, int64_t now_ns);
  // The next frame to encode when `written` samples have been written so far; `mono_of_frame`
  // gives the monotonic ns at which a house frame starts and `frame_at` the house frame at a
  // monotonic time (both nullopt without a house fit). nullopt while either side has no fit
  // yet: the caller writes silence.
  std::optional<LtcOutputPlan> Next(int64_t written,
                                    const std::function<std::optional<double>(double)>& mono_of_frame,
                                    const std::function<std::optional<double>(double)>& frame_at);
  const LtcOutputStats& stats() const { return stats_; }

 private:
  const int sample_rate_;
  const FrameRate house_;
  ClockFit playback_;            // output sample -> monotonic ns
  std::optional<int64_t> next_;  // house frame after the last planned one (not wrapped)
  LtcOutputStats stats_;
};

// ---------------------------------------------------------------------------------------------
// MIDI timecode: quarter-frame messages (F1 0nnn dddd, eight pieces over two frames) and
// full-frame SysEx (F0 7F cc 01 01 hh mm ss ff F7) from a byte stream.

enum class MtcRate { k24 = 1, k25 = 2, k2997Df = 3, k30 = 4 };
FrameRate MtcFrameRate(MtcRate rate);

struct MtcReading {
  TimecodeFields fields;
  MtcRate rate = MtcRate::k30;
  // When the frame began: for quarter frames the arrival of the piece that starts it (piece 0
  // starts the assembled frame, piece 4 the one after it); for full frames the arrival of F7.
  MonoNs arrival_ns = 0;
  bool full_frame = false;  // a jump (locate), not running code
  bool reverse = false;     // pieces arrived 7..0
};

struct MtcStats {
  int64_t bytes = 0;
  int64_t quarter_frames = 0;
  int64_t full_frames = 0;
  int64_t out_of_order = 0;  // a piece that does not follow the one before it
  int64_t malformed = 0;     // bad SysEx, data byte out of range, inconsistent fields
};

// Thread-compatible.
class MtcParser {
 public:
  // `arrival_ns` is when the first byte of `data` was read; later bytes are assumed to follow it
  // at MIDI's 3125 bytes/s (320 us a byte) when `spread_bytes` is set (raw serial input), or to
  // share its time otherwise (rawmidi reads that return one message at a time).
  std::vector<MtcReading> Feed(const uint8_t* data, size_t n, MonoNs arrival_ns,
                               bool spread_bytes = false);
  const MtcStats& stats() const { return stats_; }

 private:
  void QuarterFrame(uint8_t data, MonoNs t, std::vector<MtcReading>* out);
  void EndSysEx(MonoNs t, std::vector<MtcReading>* out);

  MtcStats stats_;
  int pending_status_ = 0;      // 0xF1 waiting for its data byte, or 0 when none
  bool in_sysex_ = false;
  std::vector<uint8_t> sysex_;
  int last_piece_ = -1;         // the piece before this one; -1: none
  int direction_ = 0;           // +1 forward (0..7), -1 reverse (7..0), 0 unknown
  int run_ = 0;                 // consecutive pieces in order in that direction
  uint8_t nibbles_[8] = {};
  MonoNs piece_time_[8] = {};
};

// ---------------------------------------------------------------------------------------------
// A HID timecode device: one input report holding hours, minutes, seconds, frames and a flags
// byte at configurable offsets (binary values; flags bit 0 = drop-frame, bit 1 = generator
// locked). With numbered reports the first byte is the report id.

struct HidReportLayout {
  int report_id = 0;  // 0: unnumbered reports (no id byte)
  int hours = 1, minutes = 2, seconds = 3, frames = 4, flags = 5;
  int min_length() const;
};

struct HidReading {
  TimecodeFields fields;
  bool generator_locked = false;
};

struct HidStats {
  int64_t reports = 0;
  int64_t wrong_length = 0;
  int64_t wrong_id = 0;
  int64_t malformed = 0;  // fields out of range
};

// Parses one report; counts what is wrong in `stats` and says what in the error.
absl::StatusOr<HidReading> ParseHidTimecodeReport(const HidReportLayout& layout,
                                                  const uint8_t* report, size_t n,
                                                  HidStats* stats);

}  // namespace duet
