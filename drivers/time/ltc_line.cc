#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "duet/time/ltc_line.h"

namespace duet {

LtcFrameLine::LtcFrameLine(int sample_rate, FrameRate house, double window_s)
    : house_(house),
      samples_per_frame_(static_cast<double>(sample_rate) * static_cast<double>(house.den()) /
                         static_cast<double>(house.num())),
      line_(Options(samples_per_frame_ * kSubsamples, house, window_s)) {}

RecentPeriodTimes::RecentPeriodTimes(int sample_rate, size_t periods)
    : ns_per_sample_(1e9 / sample_rate), keep_(std::max<size_t>(periods, 1)) {}

void RecentPeriodTimes::Add(int64_t first_sample, int64_t timestamp_ns) {
  periods_.emplace_back(first_sample, timestamp_ns);
  while (periods_.size() > keep_) periods_.pop_front();
}

std::optional<int64_t> RecentPeriodTimes::TimeOf(double sample) const {
  if (periods_.empty()) return std::nullopt;
  double best = 1e300;
  for (const auto& [first, t] : periods_) {
    best = std::min(best, static_cast<double>(t) + (sample - static_cast<double>(first)) * ns_per_sample_);
  }
  return static_cast<int64_t>(std::llround(best));
}

TimelineOptions LtcFrameLine::Options(double samples_per_frame, const FrameRate& house, double window_s) {
  TimelineOptions o;
  o.nominal_slope = samples_per_frame;   // in 1/kSubsamples of a sample
  o.tolerance = samples_per_frame / 4;  // a misdecoded label is a whole frame off
  o.confirm = 5;
  o.skip_after_lock = 1;                 // libltc's first frame can be a period off
  o.trust_after = 16;
  o.max_points = static_cast<size_t>(window_s * house.fps()) + 2;
  o.refit_every = 1;
  o.method = FitMethod::kLeastSquares;   // first_sample jitters both ways
  return o;
}

std::optional<int64_t> LtcFrameLine::Add(const LtcReading& r) {
  ++stats_.frames;
  if (r.reverse) {
    ++stats_.reverse;
    return std::nullopt;
  }
  absl::StatusOr<int64_t> frame = HouseFrameOf(r.fields, house_);
  if (!frame.ok()) {
    ++stats_.bad_labels;
    last_error_ = std::string(frame.status().message());
    return std::nullopt;
  }
  // Midnight: 23:59:59:29 -> 00:00:00:00 keeps counting up.
  const int64_t day = house_.frames_per_day();
  int64_t unwrapped = *frame + day_offset_;
  if (last_frame_ && unwrapped < *last_frame_ - day / 2) {
    day_offset_ += day;
    unwrapped += day;
  }
  const TimelineVerdict v = line_.Add(unwrapped, std::llround(r.Position() * kSubsamples));
  switch (v) {
    case TimelineVerdict::kAccepted:
    case TimelineVerdict::kDiscontinuity:
      if (v == TimelineVerdict::kDiscontinuity) ++stats_.discontinuities;
      last_frame_ = unwrapped;
      return unwrapped;
    case TimelineVerdict::kSkipped:
      ++stats_.skipped;
      return std::nullopt;
    case TimelineVerdict::kOutlier:
      ++stats_.outliers;
      return std::nullopt;
    case TimelineVerdict::kPending:
    case TimelineVerdict::kDeferred:
      return std::nullopt;
  }
  return std::nullopt;
}

std::optional<double> LtcFrameLine::SampleOf(int64_t frame) const {
  if (!line_.map()) return std::nullopt;
  return line_.map()->Map(static_cast<double>(frame)) / kSubsamples;
}

bool LtcFrameLine::valid() const { return line_.map().has_value() && line_.size() >= 2; }

void LtcFrameLine::Reset() {
  line_.Reset();
  last_frame_.reset();
  day_offset_ = 0;
}

void LtcFrameLine::Resume() { line_.Resume(); }

LtcLineStats LtcFrameLine::stats() const { return stats_; }

}  // namespace duet
