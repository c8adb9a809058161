#pragma once
// The health of a stream and its device, judged from what the stream has shown: a pure decision,
// the same for every backend. A stream is
//   - lost when the device says so or nothing arrived for the device timeout (the studio's
//     snapshot decides that);
//   - degraded when its fitted rate strays more than kRateTolerance from its nominal rate (a
//     device whose counter or clock does not mean what it says: spoofed frame numbers, a wrong
//     mode), or when its timing jitter (the fit's residual RMS) passes its bound: a quarter of a
//     frame period for stamped frame streams, 0.4 of one for arrival times, at least 2 ms, and
//     5 ms for audio periods.

#include <string>

#include "duet/drivers/device.h"

namespace duet {

struct ClockFitRecord;

inline constexpr double kRateTolerance = 1e-3;   // 1000 ppm: no crystal is that far off
inline constexpr int64_t kMinFitPoints = 16;     // fewer points say too little to judge

struct HealthVerdict {
  bool degraded = false;
  std::string reason;  // "fitted rate 59.01 Hz is 1.6 % off its nominal 60 Hz"
};

HealthVerdict JudgeStreamTiming(const StreamDescriptor& stream, const ClockFitRecord& fit);

// The jitter bound of a stream, ns.
double JitterBoundNs(const StreamDescriptor& stream);

}  // namespace duet
