#pragma once
// Epic's Live Link Face on an actor's iPhone: the realtime face stream it sends over UDP, its
// OSC remote control (liblo), and the take files it hands over with /Transport
// (reference/protocols.md section 3, hardware.md section 6).

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/drivers/device.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"

namespace duet {

// One Live Link packet (all multi-byte fields big-endian): version u8, device id and subject
// (u32 length + UTF-8), frame number u32 (the phone's timecode as a frame count), subframe
// (float32), rate numerator and denominator u32, blendshape count u8, count x float32.
struct LiveLinkPacket {
  uint8_t version = 6;
  std::string device_id;
  std::string subject;
  uint32_t frame = 0;
  float subframe = 0;
  uint32_t rate_num = 60, rate_den = 1;
  std::vector<float> values;  // in Live Link order: ARKit's enum order, then 9 head/eye angles
};

// INVALID_ARGUMENT naming the field for a packet shorter than its lengths claim, with trailing
// bytes, a zero rate, more than 255 values, or a value that is not finite.
absl::StatusOr<LiveLinkPacket> ParseLiveLinkPacket(std::string_view bytes);
std::string EncodeLiveLinkPacket(const LiveLinkPacket& p);

// An OSC message from Live Link Face (its replies: /RecordStartConfirm, /Battery, ...) as Duet
// reads it: the address, the string arguments, a float or double as a number (the battery
// level), and whether an argument had a type the app never sends (other than s, f, d, i).
struct OscReply {
  std::string path;
  std::vector<std::string> strings;
  std::optional<float> number;  // the last float or double argument
  bool malformed = false;
};
// One datagram, decoded by liblo; INVALID_ARGUMENT when it is not an OSC message.
absl::StatusOr<OscReply> DecodeOscReply(const void* data, size_t n);

// The name of value i of a Live Link packet ("EyeBlinkLeft", ..., "JawLeft" at 15, ...,
// "HeadYaw" at 52); "" past the 61.
const char* LiveLinkValueName(size_t i);
// A 61-value packet's values in the face stream's order (arkit.h: the CSV's), mapped by name.
// INVALID_ARGUMENT for another count.
absl::StatusOr<std::array<float, kFaceValues>> FaceWeightsFromLiveLink(const std::vector<float>& values);

// Config `actors[].phone`.
struct PhoneConfig {
  std::string actor;
  std::string osc_host;            // the app's OSC listener ("host:port" in the config)
  uint16_t osc_port = 0;
  uint16_t reply_port = 0;         // where Duet listens for the app's replies (0: any)
  uint16_t livelink_port = 11111;  // where Duet listens for the Live Link stream (0: any)
  std::string udid;                // optional: fetch files over USB (AFC) instead of /Transport
  std::string app_id = "com.epicgames.LiveLinkFace";  // the app whose Documents AFC reads
  double battery_floor = 0.2;      // below this the phone is not ready
  Rational face_rate{60, 1};       // the app streams at 60 fps
  int confirm_timeout_ms = 1000;   // per try of a command that expects a confirmation
  int retries = 3;
  int battery_poll_ms = 10000;
  int transfer_timeout_ms = 30000; // per file
  // Device logs (borrowed; null: not logged): each Live Link datagram before it is parsed, and
  // each OSC reply as liblo decoded it, serialised again (a datagram liblo refuses never reaches
  // Duet).
  SeamLog* livelink_log = nullptr;
  SeamLog* osc_log = nullptr;
  // Replay (borrowed; null: the network): the phone's logged Live Link datagrams and OSC replies
  // are fed, at their logged arrivals, to the same parsing (the packet parser, liblo's decoder),
  // no socket is opened and nothing is sent. A command then counts a confirm that came up to
  // kReplayConfirmSlackMs before it (the replayed command may run a little later than the
  // original did); /Transport has nothing to fetch from (a replay takes the phone's files from
  // the original take: daemon/service/phones.h).
  const DeviceReplay* replay = nullptr;
};
inline constexpr int kReplayConfirmSlackMs = 250;

// What Duet knows of the phone. `health` is one of "ok", "not on the network" (nothing was ever
// heard from it and the Live Link stream is silent), "app not answering" (its stream may run, its
// OSC does not answer), "not recording after a start", "battery low".
struct PhoneState {
  bool reachable = false;          // an OSC reply within the last 3 polls
  double battery = -1;             // 0-1, -1 when never reported
  bool recording = false;
  std::string last_timecode;       // from the last confirm
  std::string health = "not on the network";
  uint64_t packets = 0;            // Live Link packets taken
  uint64_t malformed = 0;          // Live Link packets refused
  uint64_t osc_malformed = 0;      // OSC replies with unexpected arguments
};

struct RecordStopResult {
  std::string timecode;
  std::string csv_path;            // on the phone
  std::string mov_path;
};

// A phone as a device: its one stream is the actor's face from the Live Link packets (one frame
// per packet, at the phone's rate, timed by arrival; the frame counter is the phone's timecode
// frame count), and it takes the take's recording commands.
class PhoneDevice : public Device {
 public:
  // /Slate, /Take, then /RecordStart slate take, retried until /RecordStartConfirm. DEADLINE_EXCEEDED
  // when the app never confirmed.
  virtual absl::Status RecordStart(const std::string& slate, int take) = 0;
  // /RecordStop, retried until /RecordStopConfirm with the files' paths.
  virtual absl::StatusOr<RecordStopResult> RecordStop() = 0;
  // /Transport "ip:port" path: the app connects to Duet over TCP and sends a big-endian int32
  // size, then the file, written to `dest`. Retried; DATA_LOSS for a transfer cut short.
  virtual absl::StatusOr<int64_t> Fetch(const std::string& phone_path, const std::string& dest) = 0;
  virtual PhoneState state() const = 0;
  virtual const PhoneConfig& config() const = 0;
  virtual uint16_t livelink_port() const = 0;  // bound by Start()
  virtual uint16_t reply_port() const = 0;
};

std::unique_ptr<PhoneDevice> MakeLiveLinkPhone(PhoneConfig config, const Clock* clock);

// The Live Link Face blendshape CSV's first and last row timecodes ("hh:mm:ss:ff.fff").
// INVALID_ARGUMENT for a file that is not one (no Timecode/BlendShapeCount header, rows of
// another width).
struct PhoneCsvSummary {
  std::string first_timecode, last_timecode;
  int64_t rows = 0;
  int columns = 0;
};
absl::StatusOr<PhoneCsvSummary> ReadPhoneCsv(const std::string& path);

}  // namespace duet
