#pragma once
// A device counter carried across a restart of its source: a re-opened PCM or V4L2 node counts
// from 0 again, and its first count after the restart is placed on the old counter by time
// (what the counter would read at its timestamp, never behind where it had got to), so the
// stream's index runs on and the interruption is a gap of the counts its time spans. The one
// home of that rule: drivers hand the core their raw counts and mark the first after a restart
// (`counter_restarted` on a frame, duet/drivers/device.h); the core's FrameIndexer carries the
// counter with it and decides the index from the votes of the first stamps. (An audio count's
// breaks are SampleIndexer's, duet/time/sample_index.h.)
//
// Pure. Thread-compatible.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "duet/base/clock.h"

namespace duet {

class CounterAnchor {
 public:
  // Until the first restart a raw count is its index.
  explicit CounterAnchor(double ns_per_count) : ns_per_count_(ns_per_count) {}

  // The source restarted: its next count is placed by its timestamp.
  void Restart() { restart_ = true; }

  // `n` counts from raw count `raw`, the first stamped `ts`: the stream's index of `raw`.
  int64_t Place(int64_t raw, MonoNs ts, int64_t n) {
    if (restart_) {
      const int64_t gap =
          next_ns_ == 0 ? 0 : std::max<int64_t>(0, std::llround(static_cast<double>(ts - next_ns_) / ns_per_count_));
      base_ = next_ + gap - raw;
      restart_ = false;
    }
    const int64_t index = base_ + raw;
    next_ = index + n;
    next_ns_ = ts + static_cast<MonoNs>(std::llround(static_cast<double>(n) * ns_per_count_));
    return index;
  }

  // Moves the counts since the last restart by `delta` (the stream decided the restart's place
  // from more than its first stamp).
  void Shift(int64_t delta) {
    base_ += delta;
    next_ += delta;
  }

  // Stream index minus raw count since the last restart.
  int64_t base() const { return base_; }

 private:
  double ns_per_count_;
  bool restart_ = false;
  int64_t base_ = 0;   // counts before the source's current run
  int64_t next_ = 0;   // the stream's next index
  MonoNs next_ns_ = 0;  // its expected time
};

}  // namespace duet
