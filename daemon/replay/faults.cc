#include "daemon/replay/faults.h"

#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace duet {
namespace {

absl::Status Bad(const std::string& spec, const std::string& why) {
  return absl::InvalidArgumentError(absl::StrCat("--fault ", spec, ": ", why));
}

}  // namespace

absl::StatusOr<ReplayFault> ParseReplayFault(const std::string& spec) {
  std::vector<std::string> f = absl::StrSplit(spec, ':');
  ReplayFault r;
  r.spec = std::string(spec);
  const std::string& kind = f[0];
  auto number = [&](size_t i, double lo, double hi, double* out) -> absl::Status {
    if (i >= f.size() || !absl::SimpleAtod(f[i], out) || !std::isfinite(*out) || *out < lo || *out > hi) {
      return Bad(spec, absl::StrCat("field ", i + 1, " must be a number ", lo, "-", hi));
    }
    return absl::OkStatus();
  };
  auto device = [&](bool seam_allowed) -> absl::Status {
    if (f.size() < 2 || f[1].empty()) return Bad(spec, "names no device");
    r.device = f[1];
    if (const size_t at = r.device.find('@'); at != std::string::npos) {  // "A/rig@frames"
      if (!seam_allowed) return Bad(spec, "takes a device, not a seam");
      r.seam = r.device.substr(at + 1);
      r.device = r.device.substr(0, at);
      if (r.device.empty() || r.seam.empty()) return Bad(spec, "a seam is DEVICE@SEAM");
    }
    return absl::OkStatus();
  };
  auto arity = [&](size_t n) { return f.size() == n ? absl::OkStatus() : Bad(spec, absl::StrCat("needs ", n - 1, " fields")); };
  if (kind == "drop" || kind == "dup" || kind == "reorder") {
    r.kind = kind == "drop" ? ReplayFault::Kind::kDrop : kind == "dup" ? ReplayFault::Kind::kDuplicate : ReplayFault::Kind::kReorder;
    if (auto s = arity(3); !s.ok()) return s;
    if (auto s = device(true); !s.ok()) return s;
    if (auto s = number(2, 0, 100, &r.percent); !s.ok()) return s;
  } else if (kind == "jitter") {
    r.kind = ReplayFault::Kind::kJitter;
    if (auto s = arity(3); !s.ok()) return s;
    if (auto s = device(true); !s.ok()) return s;
    if (auto s = number(2, 0, 1000, &r.ms); !s.ok()) return s;
  } else if (kind == "step") {
    r.kind = ReplayFault::Kind::kStep;
    if (auto s = arity(4); !s.ok()) return s;
    if (auto s = device(false); !s.ok()) return s;
    if (auto s = number(2, -3600, 3600, &r.at_s); !s.ok()) return s;
    if (auto s = number(3, -10000, 10000, &r.ms); !s.ok()) return s;
  } else if (kind == "unplug" || kind == "ltc-loss") {
    r.kind = kind == "unplug" ? ReplayFault::Kind::kUnplug : ReplayFault::Kind::kLtcLoss;
    if (auto s = arity(4); !s.ok()) return s;
    if (auto s = device(false); !s.ok()) return s;
    if (auto s = number(2, -3600, 3600, &r.at_s); !s.ok()) return s;
    if (auto s = number(3, 0, 3600, &r.for_s); !s.ok()) return s;
  } else if (kind == "xrun") {
    r.kind = ReplayFault::Kind::kXrun;
    if (auto s = arity(3); !s.ok()) return s;
    if (auto s = device(false); !s.ok()) return s;
    if (auto s = number(2, -3600, 3600, &r.at_s); !s.ok()) return s;
  } else if (kind == "disk-full") {
    r.kind = ReplayFault::Kind::kDiskFull;
    double b = 0;
    if (auto s = arity(2); !s.ok()) return s;
    if (auto s = number(1, 0, 1e15, &b); !s.ok()) return s;
    r.bytes = static_cast<int64_t>(b);
  } else if (kind == "slow-disk") {
    r.kind = ReplayFault::Kind::kSlowDisk;
    if (auto s = arity(2); !s.ok()) return s;
    if (auto s = number(1, 0, 60000, &r.ms); !s.ok()) return s;
  } else {
    return Bad(spec, "unknown fault (drop, dup, reorder, jitter, step, unplug, xrun, ltc-loss, disk-full, slow-disk)");
  }
  return r;
}

}  // namespace duet
