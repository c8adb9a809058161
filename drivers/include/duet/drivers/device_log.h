#pragma once
// Device logs: what each backend read at its seams (a PCM read, a datagram, a V4L2 buffer, a HID
// report...), before any parsing, so that a take can be replayed through the same parsing code
// without the hardware. A backend asks its DeviceLogSink for one SeamLog per seam when it is
// built and hands it each read; the core (daemon/core/device_log.h) keeps a rolling pre-roll of
// the records and writes them into the take's devicelog/<device>.mcap. Records are messages of
// proto/duet/devicelog/v1/devicelog.proto, their bulky bytes (field 15, `payload`) kept apart
// so that they are framed into the file without another copy.

#include <memory>
#include <string>

#include "duet/base/clock.h"

namespace google::protobuf {
class MessageLite;
}  // namespace google::protobuf

namespace duet {

// The field number every devicelog message keeps its payload bytes in.
inline constexpr int kSeamPayloadField = 15;

// The seams' schemas (proto/duet/devicelog/v1/devicelog.proto).
inline constexpr char kPcmReadSchema[] = "duet.devicelog.v1.PcmRead";
inline constexpr char kDatagramSchema[] = "duet.devicelog.v1.Datagram";
inline constexpr char kV4l2BufferSchema[] = "duet.devicelog.v1.V4l2Buffer";
inline constexpr char kHidReportSchema[] = "duet.devicelog.v1.HidReport";
inline constexpr char kMidiReadSchema[] = "duet.devicelog.v1.MidiRead";
inline constexpr char kHotplugSchema[] = "duet.devicelog.v1.Hotplug";
inline constexpr char kSeamEventSchema[] = "duet.devicelog.v1.SeamEvent";
inline constexpr char kSimFrameSchema[] = "duet.devicelog.v1.SimFrame";
inline constexpr char kSimAudioSchema[] = "duet.devicelog.v1.SimAudio";
inline constexpr char kSimTimecodeSchema[] = "duet.devicelog.v1.SimTimecode";
inline constexpr char kCommandSchema[] = "duet.devicelog.v1.Command";

struct SeamRecord {
  MonoNs arrival_ns = 0;  // when the read returned, on the studio clock
  MonoNs device_ns = 0;   // the device's own timestamp of it; 0 when it has none
  std::string header;     // the seam's message serialized without `payload`
  std::shared_ptr<const std::string> payload;  // may be null
};

// One seam of one device. Thread-safe.
class SeamLog {
 public:
  virtual ~SeamLog() = default;
  // Cheap (an atomic load): a seam builds its record only while this is true.
  virtual bool enabled() const = 0;
  // Never blocks on disk; a record the log has no room for is counted as dropped.
  virtual void Record(SeamRecord record) = 0;
};

class DeviceLogSink {
 public:
  virtual ~DeviceLogSink() = default;
  // The seam `seam` ("pcm", "udp") of `device_id` ("A/mics"), whose records are messages of
  // `schema` (a full name, "duet.devicelog.v1.PcmRead"). Never null; owned by the sink. Asking
  // twice for one seam returns the same log.
  virtual SeamLog* Seam(const std::string& device_id, const std::string& seam, const std::string& schema) = 0;
};

// A seam that records nothing: for devices built without a sink.
SeamLog* NullSeamLog();
// `sink`'s seam, or NullSeamLog() when `sink` is null.
SeamLog* SeamOf(DeviceLogSink* sink, const std::string& device_id, const std::string& seam, const std::string& schema);

// Records `header` (serialized here) and `payload` at `arrival_ns`, when `log` is enabled.
void RecordSeam(SeamLog* log, MonoNs arrival_ns, MonoNs device_ns, const google::protobuf::MessageLite& header,
                std::shared_ptr<const std::string> payload = nullptr);

}  // namespace duet
