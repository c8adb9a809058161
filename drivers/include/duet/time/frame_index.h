#pragma once
// Turns a device's frame counter into a continuous stream index. Device counters start anywhere,
// wrap at their width and restart from 0 when a camera is re-plugged or a mocap server
// restarts; the core's clock fit and slots need an index that only moves forward, by one per
// frame the device produced. A restart the device marks (`CapturedFrame::counter_restarted`: it
// re-opened the node, or its sequence went back) is carried on the old counter by time (CounterAnchor) and
// its index decided like a jump's; a wrap is unwrapped; a step the frame's timestamp cannot explain
// (backwards, or far ahead of the time that passed) is a counter jump: the frame is renumbered
// from the stream's clock fit, and since one timestamp can be an outlier, the decision waits for
// several frames on the new counter: three device stamps, whose median decides (they jitter both
// ways), or eight arrival times, whose earliest decides (they are only ever late, and a sender
// catching up after a stall delivers a burst of late frames).
// A jump therefore renumbers and loses nothing; frames lost for real (the counter and the time
// both moved on) stay a gap.
//
// Pure: no clock reads, no I/O. Thread-compatible.

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "duet/time/counter_anchor.h"
#include "duet/time/clock_fit.h"
#include "duet/drivers/device.h"

namespace duet {

struct IndexedFrame {
  int64_t index = 0;  // continuous stream index (the clock fit's x)
  std::shared_ptr<const CapturedFrame> frame;
  // The device's counter carried across the restarts it marked: frame->sequence until the
  // first one (what the bundle records as the frame's device_sequence).
  uint64_t counter = 0;
};

struct FrameIndexStats {
  int64_t wraps = 0;
  int64_t jumps = 0;     // unmarked: the counter stepped in a way its time cannot explain
  int64_t restarts = 0;  // marked by the device (counter_restarted), decided the same way
};

class FrameIndexer {
 public:
  static constexpr int kStampedVotes = 3;
  static constexpr int kArrivalVotes = 8;

  // `counter_bits` is the counter's width (1-64); `ns_per_frame` the nominal frame period;
  // `timestamps` what the device's timestamps are.
  FrameIndexer(int counter_bits, double ns_per_frame, TimestampKind timestamps = TimestampKind::kStamped);

  // Indexes `frame`; `fit` maps index -> monotonic ns (the stream's fit so far, may be empty).
  // Returns the frames now indexed, oldest first: usually just this one; none while a jump
  // collects its votes; then all frames held back.
  std::vector<IndexedFrame> Add(std::shared_ptr<const CapturedFrame> frame,
                                const std::optional<LinearMap>& fit);
  const FrameIndexStats& stats() const { return stats_; }

 private:
  // Forward steps of the raw counter from `from` to `to`, modulo its width.
  uint64_t Step(uint64_t from, uint64_t to) const;
  // Whether a counter step of `step` fits the time between two frames.
  bool Plausible(uint64_t step, MonoNs from_ns, MonoNs to_ns) const;
  // Index of the first held frame, decided from the held frames' timestamps.
  int64_t Renumber(const std::optional<LinearMap>& fit) const;
  // Starts holding frames after a jump (or a `marked` restart), with `frame` (counter `counter`)
  // the first on the new counter.
  void Hold(std::shared_ptr<const CapturedFrame> frame, uint64_t counter, bool marked);
  // Indexes and returns the held frames.
  std::vector<IndexedFrame> Release(const std::optional<LinearMap>& fit);

  const int bits_;
  const double ns_per_frame_;
  const TimestampKind timestamps_;
  const size_t votes_;
  bool started_ = false;
  uint64_t last_raw_ = 0;
  MonoNs last_ns_ = 0;
  MonoNs jump_from_ns_ = 0;  // timestamp of the last frame before the jump being held
  int64_t last_index_ = -1;
  std::vector<std::shared_ptr<const CapturedFrame>> held_;  // frames after a jump, in order
  std::vector<int64_t> held_steps_;                          // their index offsets from held_[0]
  std::vector<uint64_t> held_counters_;                      // their counters
  // The frames held begin with a marked restart: once their index is decided, the carried
  // counter is moved to agree with it (index minus counter as before the restart).
  bool hold_marked_ = false;
  int64_t offset_before_ = 0;
  CounterAnchor anchor_;
  FrameIndexStats stats_;
};

}  // namespace duet
