#include "daemon/core/health.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "daemon/core/manifest.h"

namespace duet {

double JitterBoundNs(const StreamDescriptor& stream) {
  if (stream.kind == StreamKind::kAudio) return 5e6;
  const double period_ns = 1e9 / std::max(stream.rate.value(), 1e-9);
  // Arrival times spread with the host's scheduling (the lower envelope places them all the
  // same); stamped times should not.
  const double share = stream.timestamps == TimestampKind::kArrival ? 0.4 : 0.25;
  return std::max(share * period_ns, 2e6);
}

HealthVerdict JudgeStreamTiming(const StreamDescriptor& stream, const ClockFitRecord& fit) {
  HealthVerdict v;
  if (fit.points < kMinFitPoints) return v;
  const double nominal = stream.rate.value();
  if (nominal > 0) {
    const double off = fit.fitted_rate_hz / nominal - 1;
    if (!std::isfinite(fit.fitted_rate_hz) || std::abs(off) > kRateTolerance) {
      v.degraded = true;
      v.reason = absl::StrFormat("%s: fitted rate %.6g Hz is %.3g %% off its nominal %.6g Hz", stream.name,
                                 fit.fitted_rate_hz, 100 * off, nominal);
      return v;
    }
  }
  const double bound = JitterBoundNs(stream);
  if (!std::isfinite(fit.residual_rms_ns) || fit.residual_rms_ns > bound) {
    v.degraded = true;
    v.reason = absl::StrFormat("%s: timing jitter %.3g ms RMS is above its bound of %.3g ms", stream.name,
                               fit.residual_rms_ns / 1e6, bound / 1e6);
  }
  return v;
}

}  // namespace duet
