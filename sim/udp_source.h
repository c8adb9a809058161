#pragma once
// A simulated device without streams of its own that sends UDP datagrams to a real receiver on
// loopback (the Tracker's Object Stream, the phone's Live Link packets): its thread on the sim's
// clock, and the receiver's port, asked for when it starts (the receiver, started before it, has
// bound it by then).

#include <cstdint>
#include <functional>
#include <string>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/drivers/device.h"
#include "sim/sim_thread.h"

namespace duet::sim {

class UdpSourceDevice : public Device {
 public:
  UdpSourceDevice(const Clock* clock, DeviceInfo info, std::function<uint16_t()> target_port)
      : info_(std::move(info)), target_port_(std::move(target_port)), socket_(io_, asio::ip::udp::v4()), thread_(clock) {}
  // A subclass stops the thread in its own destructor (Run uses its members).
  ~UdpSourceDevice() override = default;
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs&) override {
    const uint16_t port = target_port_();
    if (port == 0) return absl::FailedPreconditionError(absl::StrCat(info_.id, ": the receiver has no port"));
    to_ = asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), port);
    thread_.Start([this] { Run(); });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }

 protected:
  // The sending loop, on the device's thread: returns once SleepUntil says false.
  virtual void Run() = 0;
  bool SleepUntil(MonoNs deadline) { return thread_.SleepUntil(deadline); }
  // One datagram to the receiver; a send that fails is lost, as UDP's are.
  void Send(const std::string& datagram) {
    asio::error_code ec;
    socket_.send_to(asio::buffer(datagram), to_, 0, ec);
  }

 private:
  DeviceInfo info_;
  std::function<uint16_t()> target_port_;
  asio::io_context io_;
  asio::ip::udp::socket socket_;
  asio::ip::udp::endpoint to_;
  SimThread thread_;
};

}  // namespace duet::sim
