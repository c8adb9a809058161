#pragma once
// Optical mocap: the Vicon Tracker "UDP Object Stream" (reference/protocols.md section 2.1).
// One datagram = uint32 LE frame number, uint8 item count, then 75-byte items (uint8 id,
// uint16 LE size = 72, char[24] name, 3 x double translation in mm, 3 x double Euler XYZ
// rotation in radians). Frames with more objects than fit in one datagram are split across
// several datagrams that share the frame number.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/drivers/device_log.h"

namespace duet {

struct MocapObject {
  std::string name;              // at most 24 bytes on the wire
  double translation_mm[3] = {};
  double rotation_rad[3] = {};   // Euler XYZ
};

struct MocapDatagram {
  uint32_t frame_number = 0;
  std::vector<MocapObject> objects;
  int unknown_items = 0;  // items of a type other than 0 (object), skipped by their size
};

inline constexpr size_t kViconItemSize = 75;
inline constexpr size_t kViconHeaderSize = 5;
inline constexpr size_t kViconMaxDatagram = 1024;

// INVALID_ARGUMENT, naming the offset, for any datagram that does not follow the layout or
// carries a NaN or infinite value. Items of an unknown type are skipped by their size.
absl::StatusOr<MocapDatagram> ParseViconObjectStream(std::string_view bytes);
// Encodes a frame into as many datagrams as needed (each <= kViconMaxDatagram bytes).
// INVALID_ARGUMENT for a name longer than 24 bytes.
absl::StatusOr<std::vector<std::string>> EncodeViconObjectStream(
    uint32_t frame_number, const std::vector<MocapObject>& objects);

// One complete mocap frame as received: the device's frame number and when its first datagram
// arrived on the monotonic clock.
struct MocapFrame {
  uint32_t frame_number = 0;
  MonoNs arrival_ns = 0;
  std::vector<MocapObject> objects;
};

struct MocapReceiverStats {
  uint64_t datagrams = 0;
  uint64_t malformed = 0;      // rejected by the parser
  uint64_t late = 0;           // datagrams for a frame already delivered (duplicates, reordering)
  uint64_t frames = 0;
  uint64_t frame_gaps = 0;     // frame numbers skipped between delivered frames
  uint64_t unknown_items = 0;  // items of an unknown type, skipped
  uint64_t foreign = 0;        // datagrams from another address than the configured source, ignored
  uint64_t rejected = 0;       // frames whose number jumped and was not confirmed by the next ones
  uint64_t restarts = 0;       // jumps confirmed by consecutive frame numbers (a Tracker restart)
};

// Receives the Object Stream on a UDP port and reassembles frames. Owns one I/O thread, stopped
// and joined by the destructor. The callback runs on that thread and must not block.
class ViconObjectStreamReceiver {
 public:
  using FrameCallback = std::function<void(MocapFrame)>;
  // Binds `host:port` (port 0 picks a free one; see port()). `objects_per_frame` completes a
  // frame as soon as that many objects arrived; a frame is otherwise completed by the next frame
  // number. `source`: the Tracker's address; datagrams from any other are ignored and counted
  // ("" takes any). Every datagram received, from any source, goes to `log` (a devicelog
  // Datagram) before it is parsed; null: not logged.
  static absl::StatusOr<std::unique_ptr<ViconObjectStreamReceiver>> Start(
      const std::string& host, uint16_t port, size_t objects_per_frame, const Clock* clock,
      FrameCallback callback, const std::string& source = "", SeamLog* log = nullptr);
  // Replay: a receiver without a socket, fed by Feed() (`local` is the address the live one
  // was bound to, for its log).
  static absl::StatusOr<std::unique_ptr<ViconObjectStreamReceiver>> Replay(
      const std::string& local, size_t objects_per_frame, const Clock* clock, FrameCallback callback,
      const std::string& source = "", SeamLog* log = nullptr);
  virtual ~ViconObjectStreamReceiver() = default;
  // One datagram from `source` ("ip:port") that arrived at `arrival_ns`, as if received: logged,
  // filtered and parsed on the caller's thread (the callback runs there).
  virtual void Feed(std::string_view bytes, const std::string& source, MonoNs arrival_ns) = 0;
  virtual uint16_t port() const = 0;
  virtual MocapReceiverStats stats() const = 0;
};

}  // namespace duet
