#pragma once
// A clock fit that devices cannot bend: observations (x, y) of one line (house frame -> monotonic
// ns, LTC frame -> sample position, device counter -> ns) pass a gate before they reach the fit.
//
// - A point within `tolerance` of the prediction (the fit, or the last accepted point plus the
//   nominal slope before the fit is trusted) is accepted; `late_tolerance`, when set, allows a
//   later y than that (arrival times: a delivery latency is normal, an early one is not).
// - A point off the prediction is an outlier: counted, never fitted. One misdecoded or spoofed
//   timecode therefore never moves the line.
// - `confirm` consecutive off-line points that agree with each other (same nominal slope) are a
//   discontinuity: the source really jumped (a re-jammed generator, a re-plugged camera whose
//   counter restarts). The tracker refits from those points, counts the jump and reports it. A
//   caller whose recording depends on the current line holds it (`set_hold(true)`): a confirmed
//   jump is then deferred, the old line stays in force (free-running) and the jump applies when
//   the hold is released.
// - The first `skip_after_lock` points after a (re)lock are dropped (libltc's first frame after a
//   start can be a period off).
//
// Pure maths: no clock reads, no I/O. Thread-compatible: the owner serialises access.

#include <cstdint>
#include <deque>
#include <optional>
#include <utility>
#include <vector>

#include "duet/time/clock_fit.h"

namespace duet {

struct TimelineOptions {
  double nominal_slope = 1;    // y per x, e.g. ns per house frame
  double tolerance = 0;        // largest |y - predicted| accepted, in y units
  double late_tolerance = -1;  // largest y - predicted accepted; < 0: the same as tolerance
  int confirm = 4;             // agreeing off-line points that make a discontinuity
  // Agreeing points that make a discontinuity when they lie later than the line while their x
  // moved forward; < 0: `confirm`. Arrival times set it high: such a run is a reader that was
  // kept waiting (a stall, then a burst), not a jump, unless it lasts.
  int late_confirm = -1;
  int skip_after_lock = 0;     // points dropped after each (re)lock
  int trust_after = 8;         // accepted points before the fit (not the last point) predicts
  size_t max_points = 4096;    // fit window
  int refit_every = 4;
  FitMethod method = FitMethod::kLowerEnvelope;
};

enum class TimelineVerdict {
  kAccepted = 1,
  kSkipped = 2,          // warm-up after a lock
  kOutlier = 3,
  kPending = 4,          // off the line, agreeing with the points before it: a jump is forming
  kDiscontinuity = 5,    // a confirmed jump: the fit was rebuilt from the new points
  kDeferred = 6,         // a confirmed jump while held: the old line stays
};

struct TimelineStats {
  int64_t accepted = 0;
  int64_t skipped = 0;
  int64_t outliers = 0;
  int64_t discontinuities = 0;
  int64_t deferred = 0;   // points of a jump held back while the line was held
};

class TimelineTracker {
 public:
  explicit TimelineTracker(TimelineOptions options);

  TimelineVerdict Add(int64_t x, int64_t y);
  // Forgets everything (the source went away for good); statistics are kept.
  void Reset();
  // The source paused and resumes on (probably) the same line: keep the fit, drop the first
  // `skip_after_lock` points that follow.
  void Resume() { to_skip_ = options_.skip_after_lock; }
  void set_hold(bool hold);
  bool hold() const { return hold_; }
  // True when a jump was confirmed during a hold and waits for its release.
  bool jump_deferred() const { return !deferred_.empty(); }

  const std::optional<LinearMap>& map() const { return fit_.map(); }
  const FitQuality& quality() const { return fit_.quality(); }
  size_t size() const { return fit_.size(); }
  const TimelineStats& stats() const { return stats_; }
  // The last accepted point.
  std::optional<std::pair<int64_t, int64_t>> last() const { return last_; }
  // Predicted y at x from the fit (or the last point and the nominal slope); nullopt when empty.
  std::optional<double> Predict(int64_t x) const;

 private:
  bool Agrees(const std::pair<int64_t, int64_t>& a, int64_t x, int64_t y) const;
  bool Within(double y, double predicted) const;
  void Relock(const std::vector<std::pair<int64_t, int64_t>>& points);

  TimelineOptions options_;
  ClockFit fit_;
  std::optional<std::pair<int64_t, int64_t>> last_;
  std::vector<std::pair<int64_t, int64_t>> candidates_;
  bool candidates_late_ = false;  // the run began later than the line, x moving forward
  std::vector<std::pair<int64_t, int64_t>> deferred_;
  int to_skip_ = 0;
  bool hold_ = false;
  TimelineStats stats_;
};

}  // namespace duet
