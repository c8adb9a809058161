#pragma once
// The live studio in Foxglove: a read-only Foxglove WebSocket protocol v1 server
// (`foxglove.websocket.v1`, reference/hardware.md section 4) over the studio's LiveMonitor.
//
// Channels, per actor: `/<actor>/face` (foxglove.CompressedImage, the color preview JPEG),
// `/<actor>/depth` (foxglove.RawImage 16UC1, downscaled), `/<actor>/audio` (foxglove.RawAudio,
// the live microphone at 16 kHz pcm-s16); `/mocap` (foxglove.FrameTransforms, as mocap.mcap);
// `/timecode`, `/meters` and `/health` as JSON. The protobuf channels carry their schema as a
// FileDescriptorSet in the advertisement and each message as encoded, like the recorded MCAPs,
// and every message time is house time since midnight (the `time` capability sends the clock),
// so one Foxglove layout serves the live studio and the takes.
//
// A monitor hub runs only while some client subscribes to a channel that needs it; a message is
// encoded once for all its subscribers. Each client has its own bounded queue (drop-oldest,
// waiting while its socket is backed up); one whose queue keeps overflowing for the slow limit
// is closed with 1008 (policy violation). Nothing a client sends can change the studio.

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "daemon/core/studio.h"

namespace duet {

struct FoxgloveOptions {
  size_t queue = 256;                        // messages a client may have waiting
  size_t max_buffered_bytes = 1 << 20;       // in its connection before the queue waits
  int64_t slow_limit_ns = 5 * kNsPerSecond;  // overflowing this long: closed
};

class FoxgloveBridge {
 public:
  // Listens on `address` ("host:port"); `studio` is borrowed, started, and outlives the bridge.
  // INVALID_ARGUMENT for a malformed address, UNAVAILABLE when it cannot listen.
  static absl::StatusOr<std::unique_ptr<FoxgloveBridge>> Start(Studio* studio, const std::string& address,
                                                               FoxgloveOptions options = {});
  virtual ~FoxgloveBridge() = default;
  virtual uint16_t port() const = 0;
  // Clients connected, and those closed for being too slow, since the start.
  virtual size_t clients() const = 0;
  virtual uint64_t closed_slow() const = 0;
};

}  // namespace duet
