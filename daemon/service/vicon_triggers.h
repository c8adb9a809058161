#pragma once
// The Vicon capture trigger as a control protocol of the studio, both ways:
//
// - sending: when a take starts recording, a CaptureStart (Name = the take id, Notes, the
//   scenario as Description, DatabasePath, Delay = the milliseconds until the start frame) goes
//   to every configured peer; when its stop frame is set, a CaptureStop RESULT="SUCCESS" (Delay
//   until the stop frame); when it is aborted or fails while recording, RESULT="CANCEL".
// - receiving: a CaptureStart starts a take on the first frame at or after its arrival plus its
//   Delay, arming one with its Name as slate when none is armed; a CaptureStop stops the take on
//   that frame (RESULT="CANCEL" aborts it). A trigger is never echoed to the peer it came from.
//
// It translates; the studio decides (a start while a take records is refused there and logged
// here).

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/studio.h"
#include "duet/drivers/vicon_trigger.h"

namespace duet {

struct ViconTriggerCounts {
  uint64_t takes_started = 0;     // by a received CaptureStart
  uint64_t takes_stopped = 0;
  uint64_t takes_aborted = 0;
  uint64_t refused = 0;           // received, but the studio refused (a take already recording...)
};

class ViconTriggers {
 public:
  // With peers to send to, the studio's readiness has this entry: not ready while the last
  // trigger sent reached none of them.
  static constexpr const char* kReadinessId = "vicon-trigger";
  // Its device id in the device logs.
  static constexpr const char* kDeviceId = "vicon-trigger";

  // Thread-safe after Start; `studio` is borrowed until destruction.
  // With `replay` (the "vicon-trigger" device's log), the triggers received are the logged ones
  // and nothing is sent (ViconTriggerEndpoint::Start).
  static absl::StatusOr<std::unique_ptr<ViconTriggers>> Start(Studio* studio, ViconTriggerConfig config,
                                                              const Clock* clock, const DeviceReplay* replay = nullptr);
  ~ViconTriggers();

  uint16_t listen_port() const { return endpoint_->listen_port(); }
  ViconTriggerStats stats() const { return endpoint_->stats(); }
  ViconTriggerCounts counts() const;
  std::string ReadinessProblem() const;

 private:
  ViconTriggers(Studio* studio, ViconTriggerConfig config, const Clock* clock)
      : studio_(studio), config_(std::move(config)), clock_(clock) {}
  void OnTrigger(const ViconTrigger& t, const std::string& source, MonoNs arrival);
  void WatchTakes();
  // The label of the first house frame at or after `t`, and not before `not_before`.
  absl::StatusOr<std::string> LabelAt(MonoNs t, int64_t not_before = 0) const;
  int64_t DelayMsUntil(int64_t house_frame) const;

  Studio* const studio_;
  const ViconTriggerConfig config_;
  const Clock* const clock_;
  std::unique_ptr<ViconTriggerEndpoint> endpoint_;
  std::shared_ptr<EventBus::Subscription> events_;
  std::thread watcher_;

  mutable std::mutex mu_;
  std::map<std::string, std::string> started_by_;  // take id -> the peer whose trigger started it
  std::string pending_source_;                     // the peer whose start the studio is acting on
  std::set<std::string> start_sent_, stop_sent_;
  ViconTriggerCounts counts_;

  // Its own lock: the studio asks for readiness while OnTrigger holds mu_ (arming a take).
  mutable std::mutex error_mu_;
  std::string last_send_error_;  // "" after a send that reached a peer
};

// A Vicon Name as a slate: characters a slate cannot hold become '_', at most 64 bytes; "vicon"
// when nothing is left.
std::string SlateFromViconName(const std::string& name);

}  // namespace duet
