#include "daemon/core/house_clock.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "daemon/core/capture.h"

namespace duet {
namespace {

constexpr size_t kMaxEvents = 256;

TimelineOptions TrackerOptions(const FrameRate& rate, const HouseClockOptions& o) {
  TimelineOptions t;
  t.nominal_slope = 1e9 * static_cast<double>(rate.den()) / static_cast<double>(rate.num());
  t.tolerance = o.tolerance_ms * 1e6;
  t.late_tolerance = o.timestamps == TimestampKind::kStamped ? t.tolerance : t.nominal_slope / 2;
  t.confirm = o.confirm;
  t.trust_after = static_cast<int>(rate.fps());
  t.max_points = static_cast<size_t>(rate.fps() * o.window_s) + 2;
  t.refit_every = 4;
  t.method = o.timestamps == TimestampKind::kStamped ? FitMethod::kRobust : FitMethod::kLowerEnvelope;
  return t;
}

}  // namespace

const char* LockStateName(LockState s) {
  switch (s) {
    case LockState::kNoSignal: return "no_signal";
    case LockState::kAcquiring: return "acquiring";
    case LockState::kLocked: return "locked";
    case LockState::kFreeRunning: return "free_running";
  }
  return "unknown";
}

const char* HouseClockEventName(HouseClockEvent::Type t) {
  switch (t) {
    case HouseClockEvent::Type::kLocked: return "locked";
    case HouseClockEvent::Type::kFreeRunning: return "free_running";
    case HouseClockEvent::Type::kNoSignal: return "no_signal";
    case HouseClockEvent::Type::kDiscontinuity: return "discontinuity";
    case HouseClockEvent::Type::kJumpHeld: return "jump_held";
  }
  return "unknown";
}

HouseClock::HouseClock(FrameRate rate, const Clock* clock, HouseClockOptions options)
    : rate_(rate), clock_(clock), options_(options), tracker_(TrackerOptions(rate, options)),
      history_(static_cast<size_t>(std::ceil(options.window_s * rate.fps())) + 16) {}

void HouseClock::SetTimestampKind(TimestampKind kind) {
  std::lock_guard<std::mutex> lock(mu_);
  options_.timestamps = kind;
  tracker_ = TimelineTracker(TrackerOptions(rate_, options_));
}

namespace {
constexpr char kLockedDetail[] = "house timecode locked";
constexpr char kLostDetail[] = "house timecode lost; free-running on the last fit";
}  // namespace

void HouseClock::Record(HouseClockEvent::Type type, MonoNs at, std::string detail) {
  HouseClockEvent e;
  e.type = type;
  e.monotonic_ns = at;
  if (tracker_.map()) e.house_frame = static_cast<int64_t>(std::floor(tracker_.map()->Inverse(static_cast<double>(at))));
  e.detail = std::move(detail);
  events_.push_back(std::move(e));
  if (events_.size() > kMaxEvents) {
    events_.pop_front();
    ++first_event_seq_;
  }
}

void HouseClock::PushTimecode(int64_t house_frame, MonoNs timestamp_ns) {
  std::lock_guard<std::mutex> lock(mu_);
  ++readings_;
  last_reading_ns_ = clock_->Now();
  // A signal that comes back after more than the timeout (by the readings' own timestamps): its
  // loss and return go into the events at the times the readings say, whenever the watchdog
  // noticed them, so a take records the same events from the same readings (replay).
  const int64_t timeout_ns = static_cast<int64_t>(options_.signal_timeout_s * 1e9);
  const bool resumed = readings_ > 1 && tracker_.map() && timestamp_ns - last_timestamp_ns_ > timeout_ns;
  if (resumed) {
    const MonoNs lost_at = last_timestamp_ns_ + timeout_ns;
    if (reported_ == LockState::kFreeRunning && !events_.empty() &&
        events_.back().type == HouseClockEvent::Type::kFreeRunning) {
      events_.back().monotonic_ns = lost_at;
      events_.back().house_frame = static_cast<int64_t>(std::floor(tracker_.map()->Inverse(static_cast<double>(lost_at))));
    } else {
      Record(HouseClockEvent::Type::kFreeRunning, lost_at, kLostDetail);
    }
  }
  last_timestamp_ns_ = timestamp_ns;
  // Sources whose labels wrap at midnight (MTC, HID) keep counting on the house clock's line:
  // 00:00:00:00 after 23:59:59:29 is the next day's frame, not a jump back by a day.
  if (tracker_.map() && tracker_.map()->slope > 0) {
    house_frame = Timecode::NearestFrameCount(Timecode::OfFrameCount(house_frame, rate_).frames(),
                                              tracker_.map()->Inverse(static_cast<double>(timestamp_ns)), rate_);
  }
  const bool was_held_jump = tracker_.jump_deferred();
  const TimelineVerdict v = tracker_.Add(house_frame, timestamp_ns);
  FitSnapshot snapshot;
  snapshot.fit = FitRecordLocked();
  snapshot.timeline = tracker_.stats();
  history_.Add(house_frame, std::move(snapshot));
  if (v == TimelineVerdict::kDiscontinuity) {
    Record(HouseClockEvent::Type::kDiscontinuity, timestamp_ns,
           absl::StrCat("timecode jumped to frame ", house_frame, "; re-locked"));
  } else if (v == TimelineVerdict::kDeferred && !was_held_jump) {
    Record(HouseClockEvent::Type::kJumpHeld, timestamp_ns,
           absl::StrCat("timecode jumped to frame ", house_frame,
                        " during a take; free-running until the take ends"));
  }
  if (resumed && !tracker_.jump_deferred() && v != TimelineVerdict::kDiscontinuity) {
    Record(HouseClockEvent::Type::kLocked, timestamp_ns, kLockedDetail);
    events_.back().house_frame = house_frame;  // the reading's own label
    reported_ = LockState::kLocked;
  }
}

LockState HouseClock::LockLocked(MonoNs now) const {
  const bool signal = readings_ > 0 && now - last_reading_ns_ <= static_cast<int64_t>(options_.signal_timeout_s * 1e9);
  const bool trusted = tracker_.map() && tracker_.size() >= static_cast<size_t>(rate_.fps());
  if (!signal) return trusted ? LockState::kFreeRunning : LockState::kNoSignal;
  if (tracker_.jump_deferred()) return LockState::kFreeRunning;
  return trusted ? LockState::kLocked : LockState::kAcquiring;
}

LockState HouseClock::lock() const {
  std::lock_guard<std::mutex> lock(mu_);
  return LockLocked(clock_->Now());
}

std::optional<double> HouseClock::FrameAt(MonoNs t) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!tracker_.map()) return std::nullopt;
  return tracker_.map()->Inverse(static_cast<double>(t));
}

std::optional<double> HouseClock::MonoOfFrame(double frame) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!tracker_.map()) return std::nullopt;
  return tracker_.map()->Map(frame);
}

double HouseClock::drift_ppm() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!tracker_.map()) return 0;
  const double nominal = 1e9 * static_cast<double>(rate_.den()) / static_cast<double>(rate_.num());
  return (nominal / tracker_.map()->slope - 1) * 1e6;
}

ClockFitRecord HouseClock::fit_record() const {
  std::lock_guard<std::mutex> lock(mu_);
  return FitRecordLocked();
}

std::optional<FitSnapshot> HouseClock::FitAt(int64_t frame) const {
  std::lock_guard<std::mutex> lock(mu_);
  return history_.At(frame);
}

ClockFitRecord HouseClock::FitRecordLocked() const {
  if (!tracker_.map()) return {};
  return ToRecord(*tracker_.map(), tracker_.quality(),
                  options_.timestamps == TimestampKind::kStamped ? FitMethod::kRobust : FitMethod::kLowerEnvelope);
}

HouseClockStats HouseClock::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return HouseClockStats{tracker_.stats(), readings_};
}

void HouseClock::SetHold(bool hold) {
  std::lock_guard<std::mutex> lock(mu_);
  const bool applying = !hold && tracker_.jump_deferred();
  tracker_.set_hold(hold);
  if (applying) {
    Record(HouseClockEvent::Type::kDiscontinuity, clock_->Now(), "held timecode jump applied; re-locked");
  }
}

std::vector<HouseClockEvent> HouseClock::Poll(uint64_t* cursor) {
  std::lock_guard<std::mutex> lock(mu_);
  const MonoNs now = clock_->Now();
  const LockState s = LockLocked(now);
  if (s != reported_ && s != LockState::kAcquiring) {
    const HouseClockEvent::Type type = s == LockState::kLocked        ? HouseClockEvent::Type::kLocked
                                       : s == LockState::kFreeRunning ? HouseClockEvent::Type::kFreeRunning
                                                                      : HouseClockEvent::Type::kNoSignal;
    Record(type, now, s == LockState::kLocked ? kLockedDetail
                      : s == LockState::kFreeRunning ? kLostDetail
                                                     : "no house timecode");
  }
  if (s != LockState::kAcquiring) reported_ = s;
  std::vector<HouseClockEvent> out;
  if (*cursor < first_event_seq_) *cursor = first_event_seq_;
  for (uint64_t i = *cursor - first_event_seq_; i < events_.size(); ++i) out.push_back(events_[i]);
  *cursor = first_event_seq_ + events_.size();
  return out;
}

std::vector<HouseClockEvent> HouseClock::EventsBetween(MonoNs from, MonoNs to) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<HouseClockEvent> out;
  for (const HouseClockEvent& e : events_) {
    if (e.monotonic_ns >= from && e.monotonic_ns <= to) out.push_back(e);
  }
  return out;
}

}  // namespace duet
