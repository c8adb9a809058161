// The studio's disk guard (studio.h, disk_guard.h): the forecast of the take root's filesystem,
// the refusal of a start that does not fit, the warnings and the clean stop while recording.

#include <sys/statvfs.h>

#include "absl/strings/str_cat.h"
#include "daemon/core/studio.h"
#include "spdlog/spdlog.h"

namespace duet {

DiskForecast Studio::Disk() const {
  int64_t free_bytes = 0;
  struct statvfs vfs {};
  if (::statvfs(options_.root.c_str(), &vfs) == 0) free_bytes = static_cast<int64_t>(vfs.f_bavail) * vfs.f_frsize;
  // What the last complete take wrote a second (its files over its length: the compression it
  // saw included), else what the streams' formats say.
  if (catalog_ != nullptr) {
    if (auto last = catalog_->LatestTake("complete", 2.0); last.ok() && last->has_value() && (*last)->bytes > 0) {
      return ForecastDisk(free_bytes, options_.disk_reserve_bytes,
                          static_cast<double>((*last)->bytes) / (*last)->length_s, absl::StrCat("the last take (", (*last)->id, ")"));
    }
  }
  double rate = 0;
  for (const DeviceSlot& slot : devices_) {
    for (const auto& s : slot.streams) rate += FormatBytesPerSecond(s->descriptor());
  }
  return ForecastDisk(free_bytes, options_.disk_reserve_bytes, rate, "the streams' formats");
}

absl::Status Studio::CheckDiskFor(const TakeInfo& take) const {
  if (!options_.disk_guard) return absl::OkStatus();
  const double needed = take.planned_s > 0 ? take.planned_s : options_.min_take_s;
  return CheckRoomFor(Disk(), needed,
                      take.planned_s > 0 ? absl::StrCat("shot ", take.shot, "'s planned take") : std::string("min_take_s"));
}

std::optional<DeviceReadiness> Studio::DiskReadiness() const {
  if (!options_.disk_guard) return std::nullopt;
  TakeInfo take;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (armed_) take = *armed_;
  }
  absl::Status s = CheckDiskFor(take);
  if (s.ok()) return std::nullopt;
  return DeviceReadiness{"disk", false, std::string(s.message())};
}

void Studio::GuardDisk() {
  if (!options_.disk_guard) return;
  TakeInfo info;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (recorder_ == nullptr) return;
    info = recorder_->info();
  }
  // Recording, or stopping at a frame still ahead (a stop may be brought forward).
  if (info.state != TakeState::kRecording && info.state != TakeState::kStopping) return;
  if (disk_warned_take_ != info.id) {
    disk_warned_take_ = info.id;
    disk_warned_ = 0;
  }
  const DiskForecast f = Disk();
  if (f.seconds_left <= kLowDiskStopS) {
    StopRequest r;
    r.who = "duetd";
    r.reason = "low_disk";
    auto t = StopTake(r);
    if (t.ok()) {
      spdlog::error("take {}: disk: {} left above the reserve: stopped at {} (stop_reason low_disk)", t->id,
                    f.Text(), t->stop_frame ? Timecode::OfFrameCount(*t->stop_frame, options_.house_rate).ToString() : "?");
      StudioEvent e;
      e.type = StudioEvent::Type::kDeviceFault;
      e.monotonic_ns = clock_->Now();
      e.device_id = "disk";
      e.detail = absl::StrCat("low disk: take ", t->id, " stopped with ", f.Text(), " left above the reserve");
      e.health = StudioEvent::Health::kDegraded;
      events_.Publish(e);
    }
    return;
  }
  const size_t warnings = sizeof(kLowDiskWarnS) / sizeof(kLowDiskWarnS[0]);
  while (disk_warned_ < static_cast<int>(warnings) && f.seconds_left <= kLowDiskWarnS[disk_warned_]) {
    ++disk_warned_;
    spdlog::warn("take {}: disk: {} left above the reserve", info.id, f.Text());
    StudioEvent e;
    e.type = StudioEvent::Type::kDeviceFault;
    e.monotonic_ns = clock_->Now();
    e.device_id = "disk";
    e.detail = absl::StrCat("low disk: ", f.Text(), " left above the reserve");
    e.health = StudioEvent::Health::kDegraded;
    events_.Publish(e);
  }
}

}  // namespace duet
