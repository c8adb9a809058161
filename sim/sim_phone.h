#pragma once
// The simulated studio's iPhone on an actor's head rig, running Live Link Face: the app
// (sim/livelink_app.h: OSC commands, the take's blendshape CSV, /Transport) and its stream of Live
// Link packets, sent over UDP on loopback to the real `livelink` backend's receiver. Each packet
// carries the phone's timecode (jam-synced to the house: frame k of the colour camera's grid at
// its rate) and the sim's face at that frame; it is sent after the frame by the tracker's
// latency and a network's, with jitter and the studio's late outliers.

#include <cstdint>
#include <functional>
#include <memory>

#include "duet/drivers/device.h"
#include "sim/livelink_app.h"
#include "sim/sim.h"
#include "sim/udp_source.h"

namespace duet::sim {

class SimPhoneApp : public UdpSourceDevice {
 public:
  using UdpSourceDevice::UdpSourceDevice;
  // The app's OSC listener, bound when it is made (the phone device is told it before either
  // starts).
  virtual int osc_port() const = 0;
};

// Sends actor `actor_index`'s face to 127.0.0.1 on the port `target_port` returns when it starts
// (the receiver's bound Live Link port). Device "<actor>/phone-sim", without streams.
std::unique_ptr<SimPhoneApp> MakeSimPhoneApp(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index,
                                             std::function<uint16_t()> target_port);

}  // namespace duet::sim
