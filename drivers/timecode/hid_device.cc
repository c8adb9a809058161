#include <hidapi/hidapi.h>


#include <cstdio>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/replay.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

struct HidHandle {
  hid_device* dev = nullptr;
  ~HidHandle() {
    if (dev != nullptr) hid_close(dev);
  }
};

std::unique_ptr<HidHandle> OpenHid(const HidDeviceId& id) {
  auto h = std::make_unique<HidHandle>();
  std::wstring serial(id.serial.begin(), id.serial.end());
  h->dev = hid_open(id.vendor, id.product, id.serial.empty() ? nullptr : serial.c_str());
  if (h->dev == nullptr) return nullptr;
  return h;
}

class HidDeviceImpl final : public TimecodeDevice {
 public:
  HidDeviceImpl(std::string id, HidDeviceId device, HidReportLayout layout, FrameRate house, SeamLog* log,
                TimecodeReplay replay)
      : device_(std::move(device)), layout_(layout), house_(house), log_(log != nullptr ? log : NullSeamLog()),
        replay_(replay) {
    info_.id = std::move(id);
    info_.kind = "timecode";
    info_.backend = "hid";
  }
  ~HidDeviceImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(TimecodeOutput* out) override {
    if (replay_.log != nullptr) {
      // Each logged report, at its arrival, through the same parsing as a live one.
      feeder_.Start(replay_.clock, replay_.log, [this, out](const ReplayRecord& r) {
        devicelog::v1::HidReport rep;
        if (!ParseRecord(r, &rep)) return;
        const std::string& bytes = rep.payload();
        Report(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), r.arrival_ns, out);
      });
      return absl::OkStatus();
    }
    hid_init();
    auto h = OpenHid(device_);
    if (h == nullptr) {
      return absl::UnavailableError(absl::StrCat("hid_open(", absl::Hex(device_.vendor, absl::kZeroPad4), ":",
                                                 absl::Hex(device_.product, absl::kZeroPad4), "): not found or no access"));
    }
    thread_.Start([this, out, hh = std::move(h)]() mutable { Loop(out, std::move(hh)); });
    return absl::OkStatus();
  }
  void Stop() override {
    feeder_.Stop();
    thread_.Stop();
  }

 private:
  // One input report: logged as read, then parsed into a house frame.
  void Report(const uint8_t* buf, size_t n, MonoNs arrival, TimecodeOutput* out) {
    if (log_->enabled()) {
      devicelog::v1::HidReport rep;
      rep.set_path(absl::StrCat(absl::Hex(device_.vendor, absl::kZeroPad4), ":", absl::Hex(device_.product, absl::kZeroPad4)));
      RecordSeam(log_, arrival, 0, rep, std::make_shared<const std::string>(reinterpret_cast<const char*>(buf), n));
    }
    auto r = ParseHidTimecodeReport(layout_, buf, n, &stats_);
    if (!r.ok()) {
      spdlog::warn("{}: {} ({} wrong length, {} wrong id, {} malformed)", info_.id, std::string(r.status().message()),
                   stats_.wrong_length, stats_.wrong_id, stats_.malformed);
      return;
    }
    auto frame = HouseFrameOf(r->fields, house_);
    if (frame.ok()) out->PushTimecode(*frame, arrival);
  }

  void Loop(TimecodeOutput* out, std::unique_ptr<HidHandle> h) {
    uint8_t buf[65];
    ReopenBackoff backoff;
    while (!thread_.stopping()) {
      if (h == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        h = OpenHid(device_);
        if (h != nullptr) backoff.Reset();
        continue;
      }
      const int n = hid_read_timeout(h->dev, buf, sizeof buf, 200);
      const MonoNs arrival = SystemClock::Get()->Now();
      if (n == 0) continue;
      if (n < 0) {
        spdlog::warn("{}: HID read failed; reopening", info_.id);
        h.reset();
        continue;
      }
      Report(buf, static_cast<size_t>(n), arrival, out);
    }
  }

  DeviceInfo info_;
  const HidDeviceId device_;
  const HidReportLayout layout_;
  const FrameRate house_;
  SeamLog* const log_;
  const TimecodeReplay replay_;
  HidStats stats_;  // used by one thread: the live loop or the replay feeder
  DeviceThread thread_;
  ReplayFeeder feeder_;
};

}  // namespace

absl::StatusOr<HidDeviceId> ParseHidDeviceId(const std::string& text) {
  std::vector<std::string> parts = absl::StrSplit(text, absl::MaxSplits(':', 2));
  HidDeviceId id;
  uint32_t v = 0, p = 0;
  if (parts.size() < 2 || !absl::SimpleHexAtoi(parts[0], &v) || !absl::SimpleHexAtoi(parts[1], &p) ||
      v > 0xFFFF || p > 0xFFFF || parts[0].size() != 4 || parts[1].size() != 4) {
    return absl::InvalidArgumentError(absl::StrCat("HID device '", text, "' (expected vid:pid[:serial] in hex, e.g. 1d6b:0104)"));
  }
  id.vendor = static_cast<uint16_t>(v);
  id.product = static_cast<uint16_t>(p);
  if (parts.size() == 3) id.serial = parts[2];
  return id;
}

std::unique_ptr<TimecodeDevice> MakeHidTimecodeDevice(std::string id, HidDeviceId device,
                                                      HidReportLayout layout, FrameRate house, SeamLog* log,
                                                      TimecodeReplay replay) {
  return std::make_unique<HidDeviceImpl>(std::move(id), std::move(device), layout, house, log, replay);
}

}  // namespace duet
