#pragma once
// What the studio knows about each device right now: the devices' part of a StudioSnapshot.

#include <string>
#include <vector>

#include "daemon/core/capture.h"
#include "daemon/core/manifest.h"
#include "duet/drivers/device.h"

namespace duet {

struct StreamStatus {
  StreamDescriptor descriptor;
  StreamStats stats;
  ClockFitRecord fit;
};

struct DeviceStatus {
  DeviceInfo info;
  bool lost = false;
  bool degraded = false;  // streaming, but a stream's timing is off (daemon/core/health.h)
  std::string detail;
  std::vector<StreamStatus> streams;
};

}  // namespace duet
