#pragma once
// What a clock fit was after each item it took in, by the item's stream index: a take records the
// fit as its own last item left it, not as it stands whenever the writer gets round to asking, so
// the same inputs record the same fit (a replayed take's take.json equals the original's;
// docs/replay.md).

#include <cstdint>
#include <deque>
#include <optional>
#include <utility>

#include "duet/time/frame_index.h"
#include "daemon/core/manifest.h"
#include "duet/time/timeline.h"

namespace duet {

struct FitSnapshot {
  ClockFitRecord fit;        // empty (no method) before the fit exists
  TimelineStats timeline;    // the gate's counts so far
  FrameIndexStats counter;   // frame streams: counter wraps and jumps so far
};

// Bounded: the oldest snapshots go first. Thread-compatible (its owner locks).
class FitHistory {
 public:
  explicit FitHistory(size_t capacity) : capacity_(capacity > 0 ? capacity : 1) {}

  // Indices are added in the order items arrive (a stream's index order).
  void Add(int64_t index, FitSnapshot s) {
    items_.emplace_back(index, std::move(s));
    while (items_.size() > capacity_) items_.pop_front();
  }

  // The snapshot after the item `index`; without that item, after the last one before it once a
  // later one has come (so the answer no longer changes). nullopt when not (or no longer) held.
  std::optional<FitSnapshot> At(int64_t index) const {
    for (auto it = items_.rbegin(); it != items_.rend(); ++it) {
      if (it->first == index) return it->second;
      if (it->first < index) {
        if (it == items_.rbegin()) return std::nullopt;  // nothing after it yet
        return it->second;
      }
    }
    return std::nullopt;
  }

 private:
  const size_t capacity_;
  std::deque<std::pair<int64_t, FitSnapshot>> items_;
};

}  // namespace duet
