#pragma once
// The mocap device of a Vicon Tracker: its UDP Object Stream receiver (drivers/vicon/), made by
// the "vicon" backend and by the sim's mocap backend (whose server sends it datagrams on
// loopback).

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "duet/drivers/device.h"
#include "duet/drivers/mocap.h"

namespace duet {

class DeviceReplay;

// The Vicon Object Stream receiver as a mocap device with one stream carrying every object. With
// `replay` (MakeViconDevice), it binds no socket: the logged datagrams are fed to the same
// receiver at their arrival times.
class ViconDevice : public Device {
 public:
  // The UDP port bound by Start() (useful when configured as 0); 0 before Start().
  virtual uint16_t port() const = 0;
  virtual MocapReceiverStats stats() const = 0;
};

absl::StatusOr<std::unique_ptr<ViconDevice>> MakeViconDevice(const std::string& id,
                                                        const std::string& host, uint16_t port,
                                                        Rational rate, size_t objects_per_frame,
                                                        const Clock* clock, const std::string& source = "",
                                                        SeamLog* log = nullptr,
                                                        const DeviceReplay* replay = nullptr);

}  // namespace duet
