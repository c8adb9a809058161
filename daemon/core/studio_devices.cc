// The studio's devices (studio.h): adding them, the watchdog that judges their health and
// publishes its changes, readiness, the device side of a snapshot. The take state machine is in
// studio.cc, the takes on disk in studio_takes.cc.

#include <sys/statvfs.h>

#include <cmath>

#include "absl/strings/str_cat.h"
#include "daemon/core/health.h"
#include "daemon/core/studio.h"
#include "spdlog/spdlog.h"

namespace duet {

void Studio::SetTimecodeDevice(std::unique_ptr<TimecodeDevice> device) {
  house_.SetTimestampKind(device->info().timestamps);
  timecode_ = std::move(device);
}

void Studio::AddDevice(std::unique_ptr<Device> device) {
  DeviceSlot slot;
  for (const StreamDescriptor& d : device->info().streams) {
    for (const DeviceSlot& other : devices_) {
      for (const auto& s : other.streams) {
        if (s->descriptor().name == d.name && setup_error_.ok()) {
          setup_error_ = absl::InvalidArgumentError(absl::StrCat("stream ", d.name, " of ", device->info().id,
                                                                 " is also a stream of ", other.device->info().id));
        }
      }
    }
    slot.streams.push_back(std::make_unique<CaptureStream>(
        d, options_.preroll_s, options_.fit_window_s, clock_,
        [this](const std::string& dev, const std::string& stream, const std::string& detail, bool lost) {
          StudioEvent e;
          e.type = StudioEvent::Type::kDeviceFault;
          e.monotonic_ns = clock_->Now();
          e.device_id = dev;
          e.detail = absl::StrCat(stream, ": ", detail);
          e.lost = lost;
          e.health = lost ? StudioEvent::Health::kLost : StudioEvent::Health::kOk;
          events_.Publish(e);
        }));
  }
  slot.device = std::move(device);
  devices_.push_back(std::move(slot));
}

void Studio::AddHouseFollower(std::unique_ptr<HouseFollower> follower) { followers_.push_back(std::move(follower)); }

void Studio::Watchdog() {
  struct HealthSeen {
    std::optional<StudioEvent::Health> reported;  // nothing before the device's first data
    StudioEvent::Health pending = StudioEvent::Health::kOk;
    MonoNs since = 0;
  };
  std::map<std::string, HealthSeen> health;
  uint64_t timecode_cursor = 0;
  std::unique_lock<std::mutex> lock(watchdog_mu_);
  while (!stopping_) {
    clock_->WaitUntil(lock, watchdog_cv_, clock_->Now() + 250 * kNsPerMs);
    const MonoNs now = clock_->Now();
    {
      // A jump of the generator waits until no take records on the current line.
      std::lock_guard<std::mutex> take_lock(mu_);
      const bool recording = recorder_ != nullptr && (recorder_->info().state == TakeState::kRecording ||
                                                      recorder_->info().state == TakeState::kStopping);
      house_.SetHold(recording);
    }
    lock.unlock();  // the stop takes the command lock, which Shutdown may hold while it waits for us
    StopAtLongestTake();
    GuardDisk();
    lock.lock();
    if (stopping_) break;
    for (const HouseClockEvent& he : house_.Poll(&timecode_cursor)) {
      StudioEvent e;
      e.type = StudioEvent::Type::kTimecode;
      e.monotonic_ns = he.monotonic_ns;
      e.device_id = timecode_ != nullptr ? timecode_->info().id : "house-tc";
      e.timecode_type = HouseClockEventName(he.type);
      e.house_frame = he.house_frame;
      e.detail = he.detail;
      e.lost = he.type == HouseClockEvent::Type::kFreeRunning || he.type == HouseClockEvent::Type::kNoSignal;
      if (e.lost) {
        spdlog::warn("house timecode: {}", he.detail);
      } else {
        spdlog::info("house timecode: {}", he.detail);
      }
      events_.Publish(e);
    }
    // Each device's health as status shows it (DeviceStatusOf), published when it changes: lost
    // at once, degraded and back to ok once it has held for a second (jitter near its bound
    // would flap).
    for (const DeviceSlot& slot : devices_) {
      const DeviceStatus ds = DeviceStatusOf(slot, now);
      const StudioEvent::Health h = ds.lost       ? StudioEvent::Health::kLost
                                    : ds.degraded ? StudioEvent::Health::kDegraded
                                                  : StudioEvent::Health::kOk;
      HealthSeen& seen = health[ds.info.id];
      if (!seen.reported) {
        const bool any = std::any_of(ds.streams.begin(), ds.streams.end(), [](const StreamStatus& st) { return st.stats.received > 0; });
        if (!any) continue;  // still starting: not a change of health
        seen.reported = seen.pending = StudioEvent::Health::kOk;
        seen.since = now;
      }
      if (h != seen.pending) {
        seen.pending = h;
        seen.since = now;
      }
      const bool held = h == StudioEvent::Health::kLost || now - seen.since >= kNsPerSecond;
      if (h == seen.reported || !held) continue;
      seen.reported = h;
      StudioEvent e;
      e.type = StudioEvent::Type::kDeviceFault;
      e.monotonic_ns = now;
      e.device_id = ds.info.id;
      e.detail = ds.detail;
      e.health = h;
      e.lost = h == StudioEvent::Health::kLost;
      events_.Publish(e);
    }
  }
}

std::vector<DeviceStartRecord> Studio::WaitForDeviceStarts(const TakeInfo& take) {
  const std::shared_ptr<TakeRecorder> rec = FindRecorder(take.id);
  if (rec == nullptr || !take.start_frame) return {};
  const auto start_ns = house_.MonoOfFrame(static_cast<double>(*take.start_frame));
  if (!start_ns || *start_ns - clock_->Now() > int64_t{kMaxFirstFrameWaitS} * kNsPerSecond) return {};
  // An audio stream's cut settles only once half a second past the start has arrived; a second
  // beyond the device timeout covers that.
  const MonoNs deadline = *start_ns + static_cast<int64_t>((options_.device_timeout_s + 1.0) * 1e9);
  for (;;) {
    std::vector<DeviceStartRecord> starts = rec->DeviceStarts();
    const bool all = std::all_of(starts.begin(), starts.end(), [](const DeviceStartRecord& d) { return d.first_frame >= 0; });
    const MonoNs now = clock_->Now();
    if (all || now >= deadline || IsTerminal(rec->info().state) || !Pause(std::min(deadline, now + 20 * kNsPerMs))) {
      return starts;
    }
  }
}

std::vector<DeviceReadiness> Studio::Readiness() const {
  const StudioSnapshot snap = Snapshot();
  std::vector<ReadinessCheck> checks;
  {
    std::lock_guard<std::mutex> lock(checks_mu_);
    checks = checks_;
  }
  std::vector<DeviceReadiness> out = JudgeReadiness(snap.lock, snap.devices, checks);
  if (auto disk = DiskReadiness()) out.push_back(std::move(*disk));  // only when a take would not fit
  return out;
}

void Studio::AddReadinessCheck(ReadinessCheck check) {
  std::lock_guard<std::mutex> lock(checks_mu_);
  checks_.push_back(std::move(check));
}

void Studio::RemoveReadinessCheck(const std::string& id) {
  std::lock_guard<std::mutex> lock(checks_mu_);
  checks_.erase(std::remove_if(checks_.begin(), checks_.end(), [&](const ReadinessCheck& c) { return c.id == id; }),
                checks_.end());
}

std::vector<Device*> Studio::devices() const {
  std::vector<Device*> out;
  for (const DeviceSlot& slot : devices_) out.push_back(slot.device.get());
  return out;
}

DeviceStatus Studio::DeviceStatusOf(const DeviceSlot& slot, MonoNs now) const {
  DeviceStatus ds;
  ds.info = slot.device->info();
  for (const auto& s : slot.streams) {
    StreamStatus ss{s->descriptor(), s->stats(), s->fit_record()};
    const bool silent = ss.stats.received == 0 ||
                        now - ss.stats.last_arrival_ns > static_cast<int64_t>(options_.device_timeout_s * 1e9);
    if (silent) {
      ds.lost = true;
      ds.detail = absl::StrCat(s->descriptor().name, ": no data");
    } else if (!ss.stats.fault.empty()) {
      ds.detail = ss.stats.fault;
    } else if (const HealthVerdict v = JudgeStreamTiming(ss.descriptor, ss.fit); v.degraded && !ds.degraded) {
      ds.degraded = true;
      ds.detail = v.reason;
    }
    ds.streams.push_back(std::move(ss));
  }
  if (const std::string problem = slot.device->HealthProblem(); !problem.empty() && !ds.lost) {
    ds.detail = ds.degraded ? absl::StrCat(problem, "; ", ds.detail) : problem;
    ds.degraded = true;
  }
  if (ds.detail.empty()) ds.detail = "streaming";
  return ds;
}

StudioSnapshot Studio::Snapshot() const {
  StudioSnapshot snap;
  const MonoNs now = clock_->Now();
  snap.lock = house_.lock();
  if (auto f = house_.FrameAt(now)) {
    snap.now = Timecode::OfFrameCount(static_cast<int64_t>(std::floor(*f)), options_.house_rate);
  }
  snap.house_drift_ppm = house_.drift_ppm();
  if (timecode_ != nullptr) {
    DeviceStatus ds;
    ds.info = timecode_->info();
    ds.lost = snap.lock == LockState::kNoSignal || snap.lock == LockState::kFreeRunning;
    const HouseClockStats hs = house_.stats();
    ds.detail = absl::StrCat(LockStateName(snap.lock), "; ", hs.readings, " readings, ",
                             hs.timeline.outliers, " outliers, ", hs.timeline.discontinuities,
                             " jumps");
    snap.devices.push_back(ds);
  }
  for (const DeviceSlot& slot : devices_) snap.devices.push_back(DeviceStatusOf(slot, now));
  snap.disk_path = options_.root;
  struct statvfs vfs {};
  if (::statvfs(options_.root.c_str(), &vfs) == 0) {
    snap.disk_free_bytes = static_cast<uint64_t>(vfs.f_bavail) * vfs.f_frsize;
    snap.disk_total_bytes = static_cast<uint64_t>(vfs.f_blocks) * vfs.f_frsize;
    snap.disk = Disk();
  }
  {
    std::lock_guard<std::mutex> lock(last_mu_);
    snap.last_ended_take = last_ended_;
  }
  std::lock_guard<std::mutex> lock(mu_);
  snap.current_take = CurrentLocked();
  return snap;
}

absl::Status Studio::WaitForLock(int timeout_ms) const {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  while (house_.lock() != LockState::kLocked) {
    if (clock_->Now() >= deadline) return absl::UnavailableError("house timecode did not lock");
    SleepUntil(*clock_, std::min(deadline, clock_->Now() + 20 * kNsPerMs));
  }
  return absl::OkStatus();
}

}  // namespace duet
