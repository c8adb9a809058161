#pragma once
// How the simulated devices lie, shared by every one of them: the noise each adds to a true
// event time before stamping it, a frame counter that starts anywhere, wraps and restarts, and
// a stream's rate against the house rate.

#include <cstdint>
#include <random>

#include "duet/base/timecode.h"
#include "sim/sim.h"

namespace duet::sim {

// What a device adds to a true event time before stamping it, in ns: a constant latency, jitter
// uniform in [-jitter, +jitter] around it (calm: [0, jitter]), and the hostile outliers.
class Noise {
 public:
  Noise(uint32_t seed, double latency_ms, double jitter_ms, const Hostility& h)
      : rng_(seed), latency_ns_(latency_ms * 1e6), jitter_ns_(jitter_ms * 1e6), h_(h) {}
  int64_t Next() {
    const double lo = h_.two_sided ? -jitter_ns_ : 0.0;
    double v = latency_ns_ + std::uniform_real_distribution<double>(lo, jitter_ns_)(rng_);
    const double r = unit_(rng_);
    if (r < h_.outlier_rate) {
      v += std::uniform_real_distribution<double>(5e6, 30e6)(rng_);
    } else if (r < h_.outlier_rate + h_.early_rate) {
      v -= std::uniform_real_distribution<double>(1e6, 3e6)(rng_);
    }
    return std::llround(v);
  }

 private:
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  double latency_ns_, jitter_ns_;
  Hostility h_;
};

// A device's frame counter: starts at `start` (anywhere, when hostile), wraps at 2^bits and
// restarts from 0 every `counter_jump_s` or so (a re-plugged camera), losing no frame.
class Counter {
 public:
  // Hostile: starts `random_from` + [0, random_span); calm: at `fixed_start`.
  Counter(uint32_t seed, int bits, uint64_t fixed_start, uint64_t random_from, uint64_t random_span,
          const Hostility& h, double t0_ns)
      : rng_(seed), mask_(bits >= 64 ? ~uint64_t{0} : (uint64_t{1} << bits) - 1), jump_s_(h.counter_jump_s) {
    value_ = h.random_counters
                 ? random_from + std::uniform_int_distribution<uint64_t>(0, random_span - 1)(rng_)
                 : fixed_start;
    value_ &= mask_;
    ScheduleRestart(t0_ns);
  }
  // The counter for a frame captured at true time t.
  uint64_t Next(double t_ns) {
    if (jump_s_ > 0 && t_ns >= next_restart_ns_) {
      value_ = 0;
      ScheduleRestart(t_ns);
    }
    const uint64_t v = value_;
    value_ = (value_ + 1) & mask_;
    return v;
  }

 private:
  void ScheduleRestart(double from_ns) {
    next_restart_ns_ = from_ns + jump_s_ * 1e9 * std::uniform_real_distribution<double>(0.5, 1.5)(rng_);
  }
  std::mt19937_64 rng_;
  uint64_t mask_;
  double jump_s_;
  uint64_t value_ = 0;
  double next_restart_ns_ = 0;
};

// Stream rate over house rate, as a double (exact for the ratios the studio allows).
inline double RatioToHouse(const Rational& r, const FrameRate& house) {
  return (static_cast<double>(r.num) * house.den()) / (static_cast<double>(r.den) * house.num());
}

}  // namespace duet::sim
