#pragma once
// Rig identity and hotplug over libusb: a rig is its USB device (vendor, product, serial), never
// a bus position. The hotplug logic runs on a seam (UsbContext) that the real libusb context and
// a test's fake both implement.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct UsbDeviceId {
  uint16_t vid = 0, pid = 0;
  std::string serial;  // "" on a departure (libusb cannot read it then) or when it has none
  std::string path;    // "1-2.3": bus, then the port chain, as sysfs names the device
};

// Config `actors[].rig_usb`: "vid:pid:serial" (hex IDs as lsusb prints them).
struct RigUsb {
  uint16_t vid = 0, pid = 0;
  std::string serial;
  std::string ToString() const;
};
absl::StatusOr<RigUsb> ParseRigUsb(const std::string& s);

// What libusb's hotplug gives: arrivals (first every device present, LIBUSB_HOTPLUG_ENUMERATE)
// and departures. The callback runs on the context's own thread.
class UsbContext {
 public:
  using Callback = std::function<void(bool arrived, const UsbDeviceId& device)>;
  virtual ~UsbContext() = default;
  virtual absl::Status Watch(Callback callback) = 0;
  virtual void Stop() = 0;
};
// libusb's: hotplug callbacks on a thread of its own (UNAVAILABLE where the platform has no
// hotplug support).
std::unique_ptr<UsbContext> MakeLibusbContext();
using UsbContextFactory = std::function<std::unique_ptr<UsbContext>()>;

// Follows one rig's USB device through arrivals and departures. Idempotent: libusb may report an
// arrival twice, or a departure without an arrival. Thread-safe.
class RigPresence {
 public:
  // Called on a change only: present with its USB path, or gone.
  using Listener = std::function<void(bool present, const std::string& usb_path)>;
  RigPresence(RigUsb rig, Listener listener) : rig_(std::move(rig)), listener_(std::move(listener)) {}
  void OnEvent(bool arrived, const UsbDeviceId& d);
  bool present() const;
  std::string usb_path() const;
  uint64_t arrivals() const;
  uint64_t departures() const;

 private:
  const RigUsb rig_;
  const Listener listener_;
  mutable std::mutex mu_;
  bool present_ = false;
  std::string path_;
  uint64_t arrivals_ = 0, departures_ = 0;
};

}  // namespace duet
