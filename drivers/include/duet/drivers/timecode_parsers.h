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
#include "duet/base/timecode.h"
#include "duet/time/ltc_line.h"

namespace duet {

// ---------------------------------------------------------------------------------------------
// LTC (SMPTE 12M linear timecode) decoded by libltc from one mono channel.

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
  static constexpr size_t kHistory = 2 * kChunk;  // samples kept to find a frame's first edge in
  void Drain(std::vector<LtcReading>* out);
  // The frame's first transition near libltc's `off_start`, between two samples; nullopt when
  // the samples there are gone or show no edge.
  std::optional<double> FirstEdge(int64_t off_start) const;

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
