#pragma once
// Whether each device is ready to record a take: a pure decision over what the studio sees, the
// same for every backend. A device is ready when
//   - the house timecode (the timecode device) is locked;
//   - every one of its streams is delivering (not lost), with a clock fit of at least
//     kMinFitPoints points (a fresh or re-plugged stream has no trustworthy line yet), and
//     nothing degraded (timing off its nominal rate, too much jitter, or what the device itself
//     reports: a phone not on the network, its app not answering, not recording after a start,
//     its battery below the floor);
//   - a check the studio was given for a control peer (the Vicon capture trigger) has nothing
//     to report.

#include <functional>
#include <string>
#include <vector>

#include "daemon/core/device_status.h"
#include "daemon/core/house_clock.h"
#include "daemon/core/take.h"

namespace duet {

// A readiness condition that is not a device's stream: returns "" when ready, else why not.
struct ReadinessCheck {
  std::string id;                       // "vicon-trigger"
  std::function<std::string()> problem;
};

// One entry per device in `devices` (the timecode device judged by `lock`), then one per check.
std::vector<DeviceReadiness> JudgeReadiness(LockState lock, const std::vector<DeviceStatus>& devices,
                                            const std::vector<ReadinessCheck>& checks);

// The entries that are not ready, as one line: "A/rig: no data; vicon-trigger: no peer".
std::string NotReadySummary(const std::vector<DeviceReadiness>& readiness);

}  // namespace duet
