#pragma once
// Live monitoring of what the studio captures, for any number of watchers, without touching the
// capture path: a monitor thread reads the capture rings with cursors of its own (as the take
// writers do) and publishes into FanOut hubs, each watcher with its own bounded queue. It does
// the work of a kind only while someone watches it: no meters are computed for nobody.
//
// - meters: per actor, every 50 ms of audio, each microphone's peak and RMS (dBFS), clips and
//   the live flag, stamped with the capture time (the stream's clock fit at the window's first
//   sample) and the house frame it falls on;
// - audio: each microphone as 16 kHz s16 chunks of 50 ms for listening, with the house
//   position of each chunk's first sample;
// - timecode: ten times a second, the house timecode, lock state and drift.

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/core/capture.h"
#include "daemon/core/fanout.h"
#include "daemon/core/house_clock.h"
#include "daemon/core/meters.h"

namespace duet {

struct MeterUpdate {
  std::string actor;
  MonoNs capture_ns = 0;          // when the window's first sample was captured
  std::optional<int64_t> house_frame;  // the house frame it falls on (none without a house line)
  int64_t samples = 0;            // in the window (2400 at 48 kHz)
  std::vector<MicMeterReading> mics;
};

// A chunk of one microphone for listening: 16 kHz mono s16 (resampled with libsoxr), at most
// 50 ms, with the house position of its first sample.
struct AudioChunk {
  std::string actor;
  std::string mic;                     // "main", "backup"
  bool live = false;                   // the live microphone when the chunk was cut
  MonoNs capture_ns = 0;               // when its first sample was captured
  std::optional<double> house_position;  // house frame position (fractional) of its first sample
  std::vector<int16_t> pcm;
};

struct TimecodeUpdate {
  MonoNs capture_ns = 0;
  std::optional<int64_t> house_frame;  // the frame now (floor)
  LockState lock = LockState::kNoSignal;
  double drift_ppm = 0;
};

struct MonitorOptions {
  int64_t slow_limit_ns = 5 * kNsPerSecond;  // a watcher whose queue stays full this long is ended
  int poll_ms = 20;                          // how often the rings are read
};

// Thread-safe. The streams and house clock are borrowed for the monitor's lifetime.
class LiveMonitor {
 public:
  LiveMonitor(std::vector<CaptureStream*> audio_streams, const HouseClock* house, const Clock* clock,
              MonitorOptions options = {});
  ~LiveMonitor();

  FanOut<MeterUpdate>& meters() { return meters_; }
  FanOut<TimecodeUpdate>& timecode() { return timecode_; }
  FanOut<AudioChunk>& audio() { return audio_; }
  static constexpr int kListenRate = 16000;

 private:
  struct Resampler;  // one libsoxr stream, 48 kHz (the stream's rate) to 16 kHz
  struct AudioTap {
    CaptureStream* stream = nullptr;
    uint64_t cursor = 0;
    std::unique_ptr<MeterAccumulator> meters;
    std::vector<std::shared_ptr<Resampler>> listen;  // per channel, while someone listens
    int64_t listen_origin = 0;  // the device sample the resamplers started at
    int64_t listen_next = -1;   // the device sample they expect next
    bool started = false;
  };
  void Run();
  void PollAudio(bool meters, bool listen);
  void Listen(AudioTap& t, const CapturedAudio& b, const std::optional<LinearMap>& fit);

  const HouseClock* house_;
  const Clock* clock_;
  const MonitorOptions options_;
  std::vector<AudioTap> taps_;
  FanOut<MeterUpdate> meters_;
  FanOut<TimecodeUpdate> timecode_;
  FanOut<AudioChunk> audio_;
  MonoNs next_timecode_ns_ = 0;
  bool meters_running_ = false;

  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace duet
