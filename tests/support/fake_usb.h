#pragma once
// A fake libusb hotplug context: the devices "plugged in" are reported as arrivals when a watch
// starts (LIBUSB_HOTPLUG_ENUMERATE), then each Plug/Unplug as it happens, on the caller's thread
// like libusb's event thread would.

#include <algorithm>
#include <memory>
#include <mutex>
#include <vector>

#include "duet/drivers/usb.h"

namespace duet::testing {

class FakeUsbBus {
 public:
  void Plug(const UsbDeviceId& d) {
    std::vector<UsbContext::Callback> cbs;
    {
      std::lock_guard<std::mutex> lock(mu_);
      devices_.push_back(d);
      cbs = callbacks_;
    }
    for (auto& cb : cbs) cb(true, d);
  }
  void Unplug(const std::string& path) {
    std::vector<UsbContext::Callback> cbs;
    UsbDeviceId gone;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = std::find_if(devices_.begin(), devices_.end(), [&](const UsbDeviceId& d) { return d.path == path; });
      if (it == devices_.end()) return;
      gone = *it;
      gone.serial.clear();  // libusb cannot read it from a device that left
      devices_.erase(it);
      cbs = callbacks_;
    }
    for (auto& cb : cbs) cb(false, gone);
  }
  // A context on this bus, for a backend's factory.
  std::unique_ptr<UsbContext> NewContext();

 private:
  friend class FakeUsbContext;
  std::mutex mu_;
  std::vector<UsbDeviceId> devices_;
  std::vector<UsbContext::Callback> callbacks_;
};

class FakeUsbContext final : public UsbContext {
 public:
  explicit FakeUsbContext(FakeUsbBus* bus) : bus_(bus) {}
  absl::Status Watch(Callback cb) override {
    std::vector<UsbDeviceId> now;
    {
      std::lock_guard<std::mutex> lock(bus_->mu_);
      bus_->callbacks_.push_back(cb);
      now = bus_->devices_;
    }
    for (const auto& d : now) cb(true, d);
    return absl::OkStatus();
  }
  void Stop() override {
    std::lock_guard<std::mutex> lock(bus_->mu_);
    bus_->callbacks_.clear();
  }

 private:
  FakeUsbBus* bus_;
};

inline std::unique_ptr<UsbContext> FakeUsbBus::NewContext() { return std::make_unique<FakeUsbContext>(this); }

}  // namespace duet::testing
