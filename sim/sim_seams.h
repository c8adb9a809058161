#pragma once
// The simulated devices' seams for device logs: a simulated device has no bytes to parse, so its
// seam is what it hands the core (each frame, period or timecode reading, with the time it was
// handed over). These wrappers log that, then pass it on unchanged.

#include <memory>

#include "duet/base/clock.h"
#include "duet/drivers/device.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"

namespace duet::sim {

// `device` with its streams logged to `sink` (seam "frames"); `device` itself when `sink` is null.
std::unique_ptr<Device> WithSeamLog(std::unique_ptr<Device> device, DeviceLogSink* sink, const Clock* clock);
// `device`'s readings logged to `sink` (seam "timecode").
std::unique_ptr<TimecodeDevice> WithSeamLog(std::unique_ptr<TimecodeDevice> device, DeviceLogSink* sink,
                                            const Clock* clock);

// Replay: a device of `info`'s streams (the simulated device the log was made of) that pushes
// the logged frames, periods and faults of `replay` at their arrival times.
std::unique_ptr<Device> ReplayedSimDevice(DeviceInfo info, const DeviceReplay* replay, const Clock* clock);
// Likewise for the house timecode generator's readings.
std::unique_ptr<TimecodeDevice> ReplayedSimTimecode(DeviceInfo info, const DeviceReplay* replay, const Clock* clock);

}  // namespace duet::sim
