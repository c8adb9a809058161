#pragma once
// ALSA capture: the thin seam every audio backend (microphones, LTC) reads through. One
// PcmCapture reads one capture PCM through a PcmSource (alsa-lib's snd_pcm_t, a device log's
// logged reads, or the simulated studio's interface). Each Read() returns one period of
// interleaved samples, in the PCM's own bytes, with the monotonic time of its first sample:
//
//   snd_pcm_htimestamp() gives the time at which the hardware pointer stood at
//   (frames read so far + avail); the period's first sample is (avail + period) samples before
//   it. With SND_PCM_TSTAMP_TYPE_MONOTONIC this is CLOCK_MONOTONIC, the daemon's one domain.
//   Where the plugin gives no timestamp, the time of the read itself stands in (flagged).
//
// An overrun (-EPIPE) is recovered by the source (snd_pcm_prepare) and marked on the next
// period (`xrun_before`); the count runs on as read. How many samples it lost is the core's
// decision, made once for every audio stream from the periods' timestamps
// (duet/time/sample_index.h).

#include <cstdint>
#include <utility>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/audio_format.h"
#include "duet/base/clock.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"

namespace duet {

class PcmSource;
struct PcmConfig;
// Opens the PcmSource a PcmConfig names (PcmConfig::open_source).
using PcmSourceOpener = std::function<absl::StatusOr<std::unique_ptr<PcmSource>>(const PcmConfig&)>;

struct PcmConfig {
  std::string pcm = "default";
  int channels = 2;          // opened with at least this many (set_channels_near)
  int rate = 48000;
  SampleFormat format = SampleFormat::kS24_3Le;
  int period_frames = 480;
  int periods = 8;           // buffer = periods * period_frames
  // Each snd_pcm_readi() with its timing goes here (a devicelog PcmRead), before any
  // conversion; borrowed; null: not logged.
  SeamLog* log = nullptr;
  // Replay (duet/drivers/replay.h): the reads are the log's `pcm` records, each returned at its
  // arrival on `clock`, instead of alsa-lib's; everything after the read (conversion, timing,
  // overrun accounting, the seam's own log) is the same code. Both borrowed; null: live.
  const DeviceReplay* replay = nullptr;
  const Clock* clock = nullptr;
  // Another source than alsa-lib (the simulated studio's interface): everything after the read
  // is the same code. Empty: alsa-lib (or the replay). Ignored when `replay` is set.
  PcmSourceOpener open_source;
};

// What one read of a capture PCM gave, before any conversion, with the timing read beside it.
struct PcmRead {
  std::span<const uint8_t> raw;  // frames x channels samples in the PCM's format; valid until the next read
  int64_t frames = 0;
  bool have_ts = false;          // snd_pcm_htimestamp() gave a time: the hardware pointer's, when
  MonoNs ts_ns = 0;              //   `avail_after` frames were still waiting after this read
  int64_t avail_after = 0;
  int64_t queued = 0;            // without a timestamp: frames still queued, and when counted
  MonoNs counted_ns = 0;
  MonoNs arrival_ns = 0;         // when the read returned (for the log)
  int64_t xruns = 0;             // overruns the source recovered since it opened
  bool resumed = false;          // the source came back from a suspend just before this read
};

// The capture PCM below PcmCapture: one period at a time, with its timing. Owned by one thread.
class PcmSource {
 public:
  virtual ~PcmSource() = default;
  // The PCM's name (a log's records carry it), its channels and period as opened.
  virtual const std::string& name() const = 0;
  virtual int channels() const = 0;
  virtual int period_frames() const = 0;
  // Waits up to `timeout_ms` for one period; overruns are recovered here and counted in
  // PcmRead::xruns. DEADLINE_EXCEEDED when none came; UNAVAILABLE when the device went away.
  virtual absl::StatusOr<PcmRead> Read(int timeout_ms) = 0;
};

struct PcmPeriod {
  int64_t first_sample = 0;       // samples read since open (an overrun's lost ones not counted)
  MonoNs timestamp_ns = 0;        // monotonic time of first_sample
  bool timestamp_from_read = false;
  int channels = 0;               // as opened (may exceed the configured count)
  SampleFormat format = SampleFormat::kS24_3Le;  // PcmConfig::format
  std::vector<uint8_t> raw;       // interleaved, as read
  bool xrun_before = false;       // an overrun lost samples just before this period
  int64_t frames() const {
    return channels ? static_cast<int64_t>(raw.size() / (BytesPerSample(format) * static_cast<size_t>(channels))) : 0;
  }
  // The samples as full-scale int32, interleaved (for the LTC decoders).
  std::vector<int32_t> Int32Samples() const {
    std::vector<int32_t> out(raw.size() / BytesPerSample(format));
    ConvertToInt32(format, raw.data(), out.size(), out.data());
    return out;
  }
};

struct PcmStats {
  int64_t periods = 0;
  int64_t xruns = 0;
  int64_t read_timestamps = 0;  // periods timed by the read, not by the driver
};

// Owned by one capture thread.
class PcmCapture {
 public:
  // Opens and starts the PCM. UNAVAILABLE when it does not exist or is busy; INVALID_ARGUMENT
  // when it cannot do the format, rate or channels (the message lists what it offers).
  static absl::StatusOr<std::unique_ptr<PcmCapture>> Open(const PcmConfig& config);
  ~PcmCapture();
  PcmCapture(const PcmCapture&) = delete;
  PcmCapture& operator=(const PcmCapture&) = delete;

  // Waits up to `timeout_ms` for a period. DEADLINE_EXCEEDED when none came; UNAVAILABLE when
  // the device went away (reopen it).
  absl::StatusOr<PcmPeriod> Read(int timeout_ms);
  const PcmConfig& config() const { return config_; }
  int channels() const { return channels_; }
  const PcmStats& stats() const { return stats_; }
  // Test hook: called on the capture thread before each read (to stall it past the buffer).
  void set_before_read(std::function<void()> hook) { before_read_ = std::move(hook); }

 private:
  PcmCapture(PcmConfig config, std::unique_ptr<PcmSource> source);
  // A read made a period: converted, timed, logged.
  PcmPeriod FromRead(const PcmRead& r);

  PcmConfig config_;
  std::unique_ptr<PcmSource> source_;
  int channels_;
  int64_t read_total_ = 0;  // samples read
  PcmStats stats_;
  std::function<void()> before_read_;
  SeamLog* log_;
};

// ALSA playback of float samples (LTC output, duet ltc-gen). Owned by one thread.
class PcmPlayback {
 public:
  // Opens for `channels` FLOAT_LE channels at `rate` (plug layers convert). UNAVAILABLE when the
  // PCM does not exist or is busy.
  static absl::StatusOr<std::unique_ptr<PcmPlayback>> Open(const std::string& pcm, int channels, int rate);
  ~PcmPlayback();
  PcmPlayback(const PcmPlayback&) = delete;
  PcmPlayback& operator=(const PcmPlayback&) = delete;
  // Writes interleaved frames, blocking while the buffer is full; recovers underruns (counted).
  absl::Status Write(const float* frames, int64_t n);
  // Frames written but not yet played (snd_pcm_delay): the next frame written plays this many
  // frames from now.
  absl::StatusOr<int64_t> Delay();
  int64_t underruns() const { return underruns_; }

 private:
  struct Handle;
  PcmPlayback(std::unique_ptr<Handle> handle, std::string name, int channels);
  std::unique_ptr<Handle> handle_;
  std::string name_;
  int channels_;
  int64_t underruns_ = 0;
};

}  // namespace duet
