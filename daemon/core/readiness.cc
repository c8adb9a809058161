#include "daemon/core/readiness.h"

#include "absl/strings/str_cat.h"
#include "daemon/core/health.h"

namespace duet {

namespace {

DeviceReadiness JudgeDevice(LockState lock, const DeviceStatus& d) {
  DeviceReadiness r{d.info.id, false, ""};
  if (d.info.kind == "timecode") {
    if (lock != LockState::kLocked) {
      r.reason = absl::StrCat("house timecode ", LockStateName(lock));
      return r;
    }
    r.ready = true;
    return r;
  }
  if (d.lost) {
    r.reason = d.detail.empty() ? "lost" : d.detail;
    return r;
  }
  for (const StreamStatus& s : d.streams) {
    if (s.fit.points < kMinFitPoints) {
      r.reason = absl::StrCat(s.descriptor.name, ": clock fit settling (", s.fit.points, " of ", kMinFitPoints,
                              " points)");
      return r;
    }
  }
  if (d.degraded) {
    r.reason = d.detail.empty() ? "degraded" : d.detail;
    return r;
  }
  r.ready = true;
  return r;
}

}  // namespace

std::vector<DeviceReadiness> JudgeReadiness(LockState lock, const std::vector<DeviceStatus>& devices,
                                            const std::vector<ReadinessCheck>& checks) {
  std::vector<DeviceReadiness> out;
  for (const DeviceStatus& d : devices) out.push_back(JudgeDevice(lock, d));
  for (const ReadinessCheck& c : checks) {
    const std::string problem = c.problem ? c.problem() : std::string();
    out.push_back(DeviceReadiness{c.id, problem.empty(), problem});
  }
  return out;
}

std::string NotReadySummary(const std::vector<DeviceReadiness>& readiness) {
  std::string out;
  for (const DeviceReadiness& r : readiness) {
    if (r.ready) continue;
    absl::StrAppend(&out, out.empty() ? "" : "; ", r.device_id, ": ", r.reason);
  }
  return out;
}

}  // namespace duet
