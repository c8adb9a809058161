#include "duet/time/timeline.h"

#include <algorithm>
#include <cmath>

namespace duet {

TimelineTracker::TimelineTracker(TimelineOptions options)
    : options_(options),
      fit_(options.max_points, options.refit_every, options.method),
      to_skip_(options.skip_after_lock) {}

void TimelineTracker::Reset() {
  fit_ = ClockFit(options_.max_points, options_.refit_every, options_.method);
  last_.reset();
  candidates_.clear();
  deferred_.clear();
  to_skip_ = options_.skip_after_lock;
}

std::optional<double> TimelineTracker::Predict(int64_t x) const {
  if (fit_.map() && fit_.size() >= static_cast<size_t>(std::max(options_.trust_after, 2))) {
    return fit_.map()->Map(static_cast<double>(x));
  }
  if (!last_) return std::nullopt;
  return static_cast<double>(last_->second) +
         options_.nominal_slope * static_cast<double>(x - last_->first);
}

bool TimelineTracker::Agrees(const std::pair<int64_t, int64_t>& a, int64_t x, int64_t y) const {
  if (x <= a.first) return false;
  const double predicted =
      static_cast<double>(a.second) + options_.nominal_slope * static_cast<double>(x - a.first);
  return Within(static_cast<double>(y), predicted);
}

bool TimelineTracker::Within(double y, double predicted) const {
  const double late = options_.late_tolerance >= 0 ? options_.late_tolerance : options_.tolerance;
  return y - predicted <= late && predicted - y <= options_.tolerance;
}

void TimelineTracker::Relock(const std::vector<std::pair<int64_t, int64_t>>& points) {
  fit_ = ClockFit(options_.max_points, options_.refit_every, options_.method);
  for (const auto& [px, py] : points) fit_.Add(px, py);
  fit_.Refit();
  last_ = points.back();
  ++stats_.discontinuities;
}

void TimelineTracker::set_hold(bool hold) {
  hold_ = hold;
  if (!hold_ && !deferred_.empty()) {
    Relock(deferred_);
    deferred_.clear();
    candidates_.clear();
  }
}

TimelineVerdict TimelineTracker::Add(int64_t x, int64_t y) {
  if (to_skip_ > 0) {
    --to_skip_;
    ++stats_.skipped;
    return TimelineVerdict::kSkipped;
  }
  if (!last_) {
    last_ = {x, y};
    fit_.Add(x, y);
    ++stats_.accepted;
    return TimelineVerdict::kAccepted;
  }
  const std::optional<double> predicted = Predict(x);
  if (x > last_->first && predicted &&
      Within(static_cast<double>(y), *predicted)) {
    last_ = {x, y};
    fit_.Add(x, y);
    candidates_.clear();
    ++stats_.accepted;
    return TimelineVerdict::kAccepted;
  }
  // Off the line: more of a jump already held back, the start of a jump, or noise.
  if (!deferred_.empty() && Agrees(deferred_.back(), x, y)) {
    deferred_.emplace_back(x, y);
    if (deferred_.size() > options_.max_points) deferred_.erase(deferred_.begin());
    ++stats_.deferred;
    return TimelineVerdict::kDeferred;
  }
  if (!candidates_.empty() && !Agrees(candidates_.back(), x, y)) candidates_.clear();
  if (candidates_.empty()) {
    candidates_late_ = predicted && x > last_->first && static_cast<double>(y) > *predicted;
  }
  candidates_.emplace_back(x, y);
  const int needed = candidates_late_ && options_.late_confirm >= 0 ? options_.late_confirm : options_.confirm;
  if (static_cast<int>(candidates_.size()) < needed) {
    if (candidates_.size() == 1) {
      ++stats_.outliers;
      return TimelineVerdict::kOutlier;
    }
    return TimelineVerdict::kPending;
  }
  // Confirmed. The points of the forming jump were counted as outliers only once (its first).
  if (hold_) {
    deferred_.insert(deferred_.end(), candidates_.begin(), candidates_.end());
    if (deferred_.size() > options_.max_points) {
      deferred_.erase(deferred_.begin(),
                      deferred_.begin() + static_cast<std::ptrdiff_t>(deferred_.size() - options_.max_points));
    }
    stats_.deferred += static_cast<int64_t>(candidates_.size());
    candidates_.clear();
    return TimelineVerdict::kDeferred;
  }
  Relock(candidates_);
  candidates_.clear();
  return TimelineVerdict::kDiscontinuity;
}

}  // namespace duet
