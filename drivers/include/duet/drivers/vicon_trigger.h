#pragma once
// The Vicon UDP capture trigger (reference/protocols.md section 1): CaptureStart, CaptureStop
// and CaptureComplete as NUL-terminated XML datagrams, every child element carrying its datum
// in a VALUE attribute. Tracker, Shogun and Nexus send them when a capture starts and stops, and
// start or stop a capture when they receive one.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"

namespace duet {

struct ViconTrigger {
  enum class Type { kStart = 1, kStop = 2, kComplete = 3 };
  Type type = Type::kStart;
  std::string name;           // the trial (take) name
  std::string notes;
  std::string description;
  std::string database_path;
  int64_t delay_ms = 0;       // the packet precedes the capture start (or stop) by this much
  int64_t packet_id = 0;      // fresh per packet; receivers drop repeats
  std::string result;         // CaptureStop: "SUCCESS" or "CANCEL"
  std::string timecode;       // optional TimeCode element ("hh:mm:ss:ff"), "" when absent
};
const char* ViconTriggerTypeName(ViconTrigger::Type type);  // "CaptureStart", ...

// Parses one datagram (trailing NULs and whitespace between elements allowed). INVALID_ARGUMENT
// naming the problem for anything else: not XML, a DOCTYPE or entity, another root element,
// nesting, a missing or non-numeric PacketID or Delay, a CaptureStop without RESULT.
absl::StatusOr<ViconTrigger> ParseViconTrigger(std::string_view datagram);

// The datagram for `t`, NUL included. INVALID_ARGUMENT when it would not fit one Ethernet
// packet (1400 bytes), as Vicon refuses to send those too.
absl::StatusOr<std::string> FormatViconTrigger(const ViconTrigger& t);

// Config `triggers.vicon`.
struct ViconTriggerConfig {
  std::vector<std::string> send;  // "host:port" of each Vicon system to trigger
  std::string listen;             // "host:port" to receive triggers on; "" for none
  std::string database_path;      // DatabasePath sent with each trigger
  bool enabled() const { return !send.empty() || !listen.empty(); }
};

struct ViconTriggerStats {
  uint64_t received = 0;
  uint64_t duplicates = 0;   // a PacketID seen among the last 64
  uint64_t malformed = 0;
  uint64_t sent = 0;
  uint64_t send_errors = 0;
};

// A UDP endpoint that sends triggers to a list of peers and, when given a listen address,
// receives them. Owns one I/O thread; the callback runs on it and must not block for long.
class ViconTriggerEndpoint {
 public:
  // source: "ip:port" of the sender.
  using Callback = std::function<void(const ViconTrigger&, const std::string& source, MonoNs arrival)>;
  // `send_to`: "host:port" each; `listen`: "host:port" or "" for send-only (port 0: any). Each
  // datagram received goes to `log` (a devicelog Datagram) before it is parsed; null: not logged.
  // With `replay` (replay.h; borrowed) no socket is opened: the logged datagrams are parsed at
  // their arrivals on `clock`, and Send sends nothing.
  static absl::StatusOr<std::unique_ptr<ViconTriggerEndpoint>> Start(const std::vector<std::string>& send_to,
                                                                     const std::string& listen, const Clock* clock,
                                                                     Callback callback, SeamLog* log = nullptr,
                                                                     const DeviceReplay* replay = nullptr);
  virtual ~ViconTriggerEndpoint() = default;
  // Gives `t` a fresh PacketID and sends it to every peer but `except` ("ip:port", or "").
  // The PacketID used, or an error when no peer could be reached.
  virtual absl::StatusOr<int64_t> Send(ViconTrigger t, const std::string& except = "") = 0;
  virtual uint16_t listen_port() const = 0;
  virtual ViconTriggerStats stats() const = 0;
};

// "host:port" with a port of 1-65535 (0 allowed when `allow_zero`); INVALID_ARGUMENT otherwise.
absl::StatusOr<std::pair<std::string, uint16_t>> ParseHostPort(const std::string& s, bool allow_zero);

}  // namespace duet
