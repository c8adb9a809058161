// Rig identity and hotplug: RigPresence's matching, and libusb's hotplug behind UsbContext.

#include <libusb-1.0/libusb.h>

#include <atomic>
#include <deque>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "duet/drivers/usb.h"
#include "spdlog/spdlog.h"

namespace duet {

std::string RigUsb::ToString() const { return absl::StrFormat("%04x:%04x:%s", vid, pid, serial); }

absl::StatusOr<RigUsb> ParseRigUsb(const std::string& s) {
  const std::vector<std::string> p = absl::StrSplit(s, absl::MaxSplits(':', 2));
  RigUsb r;
  uint32_t vid = 0, pid = 0;
  if (p.size() != 3 || p[0].size() != 4 || p[1].size() != 4 || !absl::SimpleHexAtoi(p[0], &vid) ||
      !absl::SimpleHexAtoi(p[1], &pid) || p[2].empty()) {
    return absl::InvalidArgumentError(absl::StrCat("\"", s, "\" is not vid:pid:serial (e.g. 8086:0b07:123456789012)"));
  }
  r.vid = static_cast<uint16_t>(vid);
  r.pid = static_cast<uint16_t>(pid);
  r.serial = p[2];
  return r;
}

void RigPresence::OnEvent(bool arrived, const UsbDeviceId& d) {
  bool changed = false;
  std::string path;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (arrived) {
      if (d.vid != rig_.vid || d.pid != rig_.pid || d.serial != rig_.serial) return;
      changed = !present_ || path_ != d.path;
      present_ = true;
      path_ = d.path;
      if (changed) ++arrivals_;
    } else {
      // A departure names no serial: it is the rig's when it left from the rig's USB path.
      if (!present_ || d.path != path_ || d.vid != rig_.vid || d.pid != rig_.pid) return;
      present_ = false;
      changed = true;
      ++departures_;
    }
    path = path_;
  }
  if (changed && listener_) listener_(arrived, path);
}

bool RigPresence::present() const {
  std::lock_guard<std::mutex> lock(mu_);
  return present_;
}
std::string RigPresence::usb_path() const {
  std::lock_guard<std::mutex> lock(mu_);
  return path_;
}
uint64_t RigPresence::arrivals() const {
  std::lock_guard<std::mutex> lock(mu_);
  return arrivals_;
}
uint64_t RigPresence::departures() const {
  std::lock_guard<std::mutex> lock(mu_);
  return departures_;
}

namespace {

std::string PathOf(libusb_device* dev) {
  uint8_t ports[8];
  const int depth = libusb_get_port_numbers(dev, ports, 8);
  std::string path = absl::StrCat(libusb_get_bus_number(dev), "-");
  for (int i = 0; i < depth; ++i) absl::StrAppend(&path, i ? "." : "", ports[i]);
  return path;
}

// Hotplug callbacks may not do synchronous I/O (reading the serial is one), so arrivals are
// queued and completed on the event thread between libusb_handle_events calls.
class LibusbContext final : public UsbContext {
 public:
  ~LibusbContext() override { Stop(); }

  absl::Status Watch(Callback callback) override {
    callback_ = std::move(callback);
    if (libusb_init(&ctx_) != 0) return absl::UnavailableError("libusb_init failed");
    if (!libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) return absl::UnavailableError("libusb has no hotplug support here");
    const int rc = libusb_hotplug_register_callback(
        ctx_, static_cast<libusb_hotplug_event>(LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT),
        LIBUSB_HOTPLUG_ENUMERATE, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY, &OnHotplug, this,
        &handle_);
    if (rc != LIBUSB_SUCCESS) return absl::UnavailableError(absl::StrCat("libusb_hotplug_register_callback: ", libusb_error_name(rc)));
    thread_ = std::thread([this] { Loop(); });
    return absl::OkStatus();
  }
  void Stop() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (ctx_ != nullptr) {
      libusb_hotplug_deregister_callback(ctx_, handle_);
      for (auto& [dev, arrived] : queue_) libusb_unref_device(dev);
      queue_.clear();
      libusb_exit(ctx_);
      ctx_ = nullptr;
    }
  }

 private:
  static int OnHotplug(libusb_context*, libusb_device* dev, libusb_hotplug_event event, void* user) {
    auto* self = static_cast<LibusbContext*>(user);
    self->queue_.emplace_back(libusb_ref_device(dev), event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED);
    return 0;
  }
  void Drain() {
    while (!queue_.empty()) {
      auto [dev, arrived] = queue_.front();
      queue_.pop_front();
      UsbDeviceId id;
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(dev, &d) == 0) {
        id.vid = d.idVendor;
        id.pid = d.idProduct;
      }
      id.path = PathOf(dev);
      libusb_device_handle* h = nullptr;
      if (arrived && d.iSerialNumber != 0 && libusb_open(dev, &h) == 0) {
        unsigned char buf[128] = {};
        if (libusb_get_string_descriptor_ascii(h, d.iSerialNumber, buf, sizeof buf) > 0) id.serial = reinterpret_cast<char*>(buf);
        libusb_close(h);
      }
      libusb_unref_device(dev);
      if (callback_) callback_(arrived, id);
    }
  }
  void Loop() {
    Drain();  // the ENUMERATE pass happened inside register
    while (!stop_) {
      timeval tv{0, 200'000};
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
      Drain();
    }
  }

  libusb_context* ctx_ = nullptr;
  libusb_hotplug_callback_handle handle_ = 0;
  Callback callback_;
  std::deque<std::pair<libusb_device*, bool>> queue_;  // event thread only (callbacks run inside it)
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

std::unique_ptr<UsbContext> MakeLibusbContext() { return std::make_unique<LibusbContext>(); }

}  // namespace duet
