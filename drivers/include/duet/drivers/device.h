#pragma once
// The device interfaces. A device owns its I/O threads and pushes what it captures into the
// StreamOutputs the core hands it; it never decides anything about takes. Drivers never call
// gRPC; the core never makes a device syscall.

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "duet/base/audio_format.h"
#include "duet/base/clock.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/mocap.h"

namespace duet {

enum class StreamKind { kAudio = 1, kColor = 2, kDepth = 3, kMocap = 4, kFace = 5 };
const char* StreamKindName(StreamKind kind);

// An exact rate in frames (or samples) per second.
struct Rational {
  int64_t num = 0;
  int64_t den = 1;
  double value() const { return static_cast<double>(num) / static_cast<double>(den); }
  std::string ToString() const;
  friend bool operator==(const Rational&, const Rational&) = default;
};

// How a stream's (or a timecode source's) timestamps relate to the events they time. The core
// picks its clock fit from this: a lower envelope for arrival times, a robust line for stamps.
enum class TimestampKind {
  kArrival = 1,  // a read or arrival time on the host: never early, late by a varying latency
  kStamped = 2,  // stamped at the event by the device or its driver: jitter both ways, outliers
};

struct StreamDescriptor {
  std::string name;       // unique in the studio: "A/color", "A/audio", "mocap"
  StreamKind kind = StreamKind::kColor;
  std::string actor;      // "" when the stream carries several actors (mocap)
  std::string device_id;
  Rational rate;          // frames per second, or samples per second for audio
  int width = 0;          // pixels (color, depth)
  int height = 0;
  std::string format;     // "jpeg", "16UC1", "vicon-objects", "s24", "arkit-61"
  std::vector<std::string> channel_names;  // audio: one per interleaved channel
  TimestampKind timestamps = TimestampKind::kArrival;
  int counter_bits = 32;  // frame streams: the device's frame counter wraps at 2^counter_bits
  // Frame streams whose frames carry the device's own timecode (a phone jammed to house
  // timecode): the recorder places a frame by it where it agrees with the clock fit.
  bool timecode_placed = false;
  // Audio: the format its periods come in and its BWF keeps (`format` is its bundle name,
  // SampleFormatStreamName of this).
  SampleFormat sample_format = SampleFormat::kS24_3Le;
};

// What every captured frame carries: the device's own frame counter and its timestamp. Each
// stream kind has its own frame type below; a stream accepts only its kind's.
struct CapturedFrame {
  uint64_t sequence = 0;         // the device's own frame counter, as the device counts it
  // The device's counter began again before this frame (a re-opened V4L2 node counts from 0):
  // the core places `sequence` on the stream's counter by time (duet/time/counter_anchor.h).
  bool counter_restarted = false;
  MonoNs timestamp_ns = 0;       // the device's timestamp of the frame (monotonic domain)
  int64_t timecode_frame = -1;   // the device's timecode of it: frames since midnight at the
                                 // stream's rate; -1 when it has none
  virtual ~CapturedFrame() = default;
};

// What a camera says about its own clocks beside a frame (UVC metadata): the driver's receive
// time of the payload, the USB frame number, the camera's clocks from the payload header; D4XX
// cameras add their firmware frame counter and optical timestamp.
struct HardwareClock {
  MonoNs host_ns = 0;          // the driver's reception time of the (last) payload header
  uint16_t usb_sof = 0;        // USB frame number at that time
  bool has_pts = false;
  uint32_t pts = 0;            // presentation time, camera clock ticks
  bool has_scr = false;
  uint32_t scr_stc = 0;        // source clock at the time of the SCR
  uint16_t scr_sof = 0;        // the 11-bit USB SOF counter with it
  bool has_frame_counter = false;
  uint32_t frame_counter = 0;  // D4XX capture timing: the camera's frame counter
  uint32_t optical_us = 0;     // D4XX capture timing: optical timestamp, us
  int headers = 0;             // payload headers the metadata buffer held
};

// A color (JPEG bytes) or depth (little-endian 16-bit pixels, row-major) image.
struct ImageFrame final : CapturedFrame {
  std::string data;
  std::optional<HardwareClock> hardware_clock;  // where the camera has a metadata node
};

// Every rigid object the mocap system tracked in one frame.
struct MocapObjectsFrame final : CapturedFrame {
  std::vector<MocapObject> objects;
};

// Face weights: the 52 ARKit blendshapes in Live Link Face order, then head yaw, pitch, roll
// and both eyes' yaw, pitch, roll (radians).
inline constexpr size_t kFaceValues = 61;
struct FaceFrame final : CapturedFrame {
  std::array<float, kFaceValues> weights{};
};

// An audio device's own timecode: LTC on a spare input of the microphones' interface, decoded
// and fitted by the device. House frame `frame` begins at sample `sample` of the stream's counter
// and frames lie `samples_per_frame` apart, so the core can cut the stream on its own sample clock
// instead of through timestamps (docs/backend-alsa.md).
struct AudioTimecodeLine {
  int64_t frame = 0;             // house frames since midnight, unwrapped past midnight
  double sample = 0;             // fitted position of that frame's first bit
  double samples_per_frame = 0;
};

// A period of interleaved audio with its native timing.
struct CapturedAudio {
  // Index of the first frame in the device's sample counter. A driver hands over its source's
  // count (samples read since the PCM was opened); the core carries it across the breaks the
  // driver marks below, so a consumer of the stream sees the stream's count, gaps included.
  int64_t first_sample = 0;
  // The source's counter began again before this period (a re-opened PCM), or ran on past
  // samples lost to an overrun: the core decides the samples lost and places the period
  // (duet/time/sample_index.h), and shifts `timecode_line` with it.
  bool counter_restarted = false;
  bool overrun = false;
  MonoNs timestamp_ns = 0;       // when that sample was captured (ALSA htimestamp)
  int channels = 0;
  // The samples as the device gave them, `channels` interleaved, in `format`: what the take's
  // BWF holds, byte for byte. ConvertToInt32 gives their values.
  SampleFormat format = SampleFormat::kS24_3Le;
  std::vector<uint8_t> data;
  // Set while the device decodes LTC on its own input and its line is fitted, on the count
  // `first_sample` is on.
  std::optional<AudioTimecodeLine> timecode_line;
  int64_t frames() const {
    return channels ? static_cast<int64_t>(data.size() / (BytesPerSample(format) * static_cast<size_t>(channels))) : 0;
  }
  // `values` (full-scale int32, interleaved) in `format`, for sources that compute values.
  void SetInt32Samples(const std::vector<int32_t>& values) {
    data.resize(values.size() * BytesPerSample(format));
    ConvertFromInt32(format, values.data(), values.size(), data.data());
  }
  // The values as full-scale int32, interleaved (for meters and decisions; never written).
  std::vector<int32_t> Int32Samples() const {
    std::vector<int32_t> out(data.size() / BytesPerSample(format));
    ConvertToInt32(format, data.data(), out.size(), out.data());
    return out;
  }
};

// Implemented by the core. Thread-safe; may be called from any device thread; never blocks on
// disk or network.
class StreamOutput {
 public:
  virtual ~StreamOutput() = default;
  // Each stream takes its kind's type (color and depth: ImageFrame); a frame of another kind
  // is counted and dropped.
  virtual void PushImage(std::shared_ptr<const ImageFrame> frame) = 0;
  virtual void PushMocap(std::shared_ptr<const MocapObjectsFrame> frame) = 0;
  virtual void PushFace(std::shared_ptr<const FaceFrame> frame) = 0;
  virtual void PushAudio(std::shared_ptr<const CapturedAudio> audio) = 0;
  // The device lost or regained its stream (unplugged, ENODEV, xrun storm).
  virtual void ReportFault(const std::string& detail, bool lost) = 0;
};

// Implemented by the core: house timecode as decoded, with the time its first bit arrived.
class TimecodeOutput {
 public:
  virtual ~TimecodeOutput() = default;
  virtual void PushTimecode(int64_t house_frame, MonoNs timestamp_ns) = 0;
};

// Implemented by the core: the house clock's map, for devices that follow it (LTC output).
class HouseTime {
 public:
  virtual ~HouseTime() = default;
  // Fractional house frame at monotonic time t, and the monotonic time a house frame starts;
  // nullopt before the house clock has a fit.
  virtual std::optional<double> FrameAt(MonoNs t) const = 0;
  virtual std::optional<double> MonoOfFrame(double frame) const = 0;
};

// A device that follows house time instead of capturing (LTC output jamming cameras and
// recorders). Start() and Stop() are called from one control thread.
class HouseFollower {
 public:
  virtual ~HouseFollower() = default;
  virtual const std::string& id() const = 0;
  // `house` is borrowed until Stop() returns.
  virtual absl::Status Start(const HouseTime* house) = 0;
  virtual void Stop() = 0;
};

// The core's outputs for the streams of one device, bound by stream name ("A/color").
class StreamOutputs {
 public:
  void Bind(const std::string& stream, StreamOutput* output) { outputs_[stream] = output; }
  // The output bound to `stream`; NOT_FOUND naming it when none is.
  absl::StatusOr<StreamOutput*> For(const std::string& stream) const;

 private:
  std::map<std::string, StreamOutput*> outputs_;
};

struct DeviceInfo {
  std::string id;       // "A/rig", "mocap", "house-tc"
  std::string kind;     // "head_rig", "mocap", "timecode"
  std::string backend;  // "sim", "vicon-udp"
  std::vector<StreamDescriptor> streams;
  TimestampKind timestamps = TimestampKind::kArrival;  // timecode devices: their readings' times
};

// A capture device. Start() and Stop() are called from one control thread.
class Device {
 public:
  virtual ~Device() = default;
  virtual const DeviceInfo& info() const = 0;
  // `outputs` binds each of info().streams by name; borrowed until Stop() returns.
  virtual absl::Status Start(const StreamOutputs& outputs) = 0;
  virtual void Stop() = 0;
  // What keeps a device that is streaming from being fully usable, in words ("battery low");
  // empty when nothing does. The studio shows it as the device's degraded health.
  virtual std::string HealthProblem() const { return {}; }
};

class TimecodeDevice {
 public:
  virtual ~TimecodeDevice() = default;
  virtual const DeviceInfo& info() const = 0;
  virtual absl::Status Start(TimecodeOutput* output) = 0;
  virtual void Stop() = 0;
  // The level of the signal timecode is read from (LTC: of the last decoded frame), for
  // monitoring; nullopt for a source without one, or while nothing decodes.
  virtual std::optional<double> SignalLevelDbfs() const { return std::nullopt; }
};

}  // namespace duet
