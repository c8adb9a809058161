#pragma once
// Live monitoring of what the studio captures, for any number of watchers, without touching the
// capture path: a monitor thread reads the capture rings with cursors of its own (as the take
// writers do) and publishes into FanOut hubs, each watcher with its own bounded queue. It does
// the work of a kind only while someone watches it: no meters are computed for nobody.
//
// - meters: per actor, every 50 ms of audio, each microphone's peak and RMS (dBFS), clips and
//   the live flag (while a take records, the take's own choice: LiveMicLedger; a window the
//   take has not judged yet waits up to kLiveMicHoldNs for it), stamped with the capture time (the stream's clock fit at the window's first
//   sample) and the house frame it falls on;
// - audio: each microphone as 16 kHz s16 chunks of 50 ms for listening, with the house
//   position of each chunk's first sample;
// - timecode: ten times a second, the house timecode, lock state and drift, and the LTC level
//   where LTC is the source;
// - face: per actor, color and depth previews (downscaled JPEG, depth false-coloured) and the
//   face weights, at most 15 a second each, encoded once for every watcher of that actor and
//   only while someone watches it;
// - mocap: per actor, the root's position and heading and how many segments are visible, with
//   the mocap stream's achieved rate, at most 30 a second.
//
// Audio runs on one thread, pictures and mocap on another, so encoding a JPEG never delays a
// meter.

#include <array>
#include <atomic>
#include <deque>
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
#include "daemon/core/preview_image.h"

namespace duet {

struct MeterUpdate {
  std::string actor;
  MonoNs capture_ns = 0;          // when the window's first sample was captured
  std::optional<int64_t> house_frame;  // the house frame it falls on (none without a house line)
  int64_t samples = 0;            // in the window (2400 at 48 kHz)
  int64_t first_sample = 0;       // the device sample it begins at (the stream's own numbering)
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
  std::string source;                       // the timecode backend ("sim", "ltc"); "" without one
  std::optional<double> source_level_dbfs;  // LTC: the level of the last decoded frame
};

// One of a face's previews, or its weights. Shared by every watcher (encoded once).
struct FaceUpdate {
  enum class Kind { kColor, kDepth, kWeights };
  Kind kind = Kind::kColor;
  std::string actor;
  MonoNs capture_ns = 0;
  std::optional<int64_t> house_frame;  // the house frame the frame falls on, as a take places it
  int64_t stream_frame = 0;            // its frame number at its own rate, as a take numbers it
  PreviewImage image;                  // color, depth
  std::array<float, kFaceValues> weights{};  // weights: ARKit order, then head and eye pose
};
using FaceItem = std::shared_ptr<const FaceUpdate>;

struct ActorRoot {
  std::string actor;
  bool tracked = false;            // its root object ("<actor>_Hips") was in the frame
  double position_mm[3] = {};      // Vicon world (Z up)
  double heading_deg = 0;          // the root's turn about the vertical; 0 faces +Y, +90 faces -X
  int segments_visible = 0;        // "<actor>_*" objects in this frame
  int segments_expected = 0;       // the most seen in one frame since monitoring began
};

struct MocapUpdate {
  MonoNs capture_ns = 0;
  std::optional<int64_t> house_frame;
  int64_t stream_frame = 0;
  double achieved_hz = 0;          // frames the stream delivered over the last second
  double nominal_hz = 0;
  std::vector<ActorRoot> actors;
  std::vector<MocapObject> objects;  // every object of the frame, as the stream delivered them
};

// The longest a meter window waits for a recording take to judge its samples' live mic (the
// take's writer runs a poll or two behind the monitor); after that it shows the take's choice so
// far, which a switch decided meanwhile can still overtake.
inline constexpr MonoNs kLiveMicHoldNs = 300 * kNsPerMs;

struct MonitorOptions {
  int64_t slow_limit_ns = 5 * kNsPerSecond;  // a watcher whose queue stays full this long is ended
  int poll_ms = 20;                          // how often the rings are read
  double max_preview_fps = 15;               // per face stream
  double max_mocap_hz = 30;
  int preview_width = 320;                   // at most
};

// Thread-safe. The streams, house clock and timecode source (null: none) are borrowed for the
// monitor's lifetime.
class LiveMonitor {
 public:
  LiveMonitor(std::vector<CaptureStream*> streams, const HouseClock* house, const TimecodeDevice* source,
              const Clock* clock, MonitorOptions options = {});
  ~LiveMonitor();

  FanOut<MeterUpdate>& meters() { return meters_; }
  FanOut<TimecodeUpdate>& timecode() { return timecode_; }
  FanOut<AudioChunk>& audio() { return audio_; }
  FanOut<MocapUpdate>& mocap() { return mocap_; }
  bool has_mocap() const { return mocap_tap_.has_value(); }
  // An actor's face hub; null for an actor without a color, depth or face stream.
  FanOut<FaceItem>* face(const std::string& actor);
  // The actors with a face hub.
  std::vector<std::string> face_actors() const;
  const MonitorOptions& options() const { return options_; }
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
    // Meter windows a recording take has not judged yet, oldest first, with when each was held.
    std::deque<std::pair<MeterUpdate, MonoNs>> held;
  };
  // Publishes `t`'s held windows the take has judged (or that waited kLiveMicHoldNs), in order.
  void ReleaseHeld(AudioTap& t, MonoNs now);
  // A frame stream the pictures thread reads while someone watches.
  struct FrameTap {
    CaptureStream* stream = nullptr;
    uint64_t cursor = 0;
    bool started = false;
    MonoNs next_due_ns = 0;  // the next frame taken is the first captured at or after this
    std::deque<MonoNs> recent;  // mocap: capture times over the last second
    bool warned = false;        // a frame could not be previewed (said once)
  };
  void Run();
  void RunPictures();
  void PollAudio(bool meters, bool listen);
  // `values`: b's samples as full-scale int32.
  void Listen(AudioTap& t, const CapturedAudio& b, const std::vector<int32_t>& values,
              const std::optional<LinearMap>& fit);
  void PollFace(FrameTap& t, FanOut<FaceItem>& hub);
  void PollMocap(FrameTap& t);
  // Reads what arrived since the last call; the first call only moves the cursor to the newest.
  std::vector<std::shared_ptr<const IndexedFrame>> Fresh(FrameTap& t);
  // The capture time, stream frame and house frame of a frame, as a take would place it.
  void Place(const FrameTap& t, const IndexedFrame& f, const std::optional<LinearMap>& fit, MonoNs* capture,
             int64_t* stream_frame, std::optional<int64_t>* house_frame) const;

  const HouseClock* house_;
  const TimecodeDevice* source_;
  const Clock* clock_;
  const MonitorOptions options_;
  std::vector<AudioTap> taps_;
  FanOut<MeterUpdate> meters_;
  FanOut<TimecodeUpdate> timecode_;
  FanOut<AudioChunk> audio_;
  FanOut<MocapUpdate> mocap_;
  std::map<std::string, std::unique_ptr<FanOut<FaceItem>>> face_;
  MonoNs next_timecode_ns_ = 0;
  bool meters_running_ = false;

  // The pictures thread's own.
  std::map<std::string, std::vector<FrameTap>> face_taps_;  // per actor
  std::optional<FrameTap> mocap_tap_;
  std::vector<std::string> actors_;
  std::map<std::string, int> segments_expected_;
  PreviewEncoder encoder_;

  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::thread thread_;
  std::thread pictures_;
};

}  // namespace duet
