#pragma once
// House timecode: the fitted map house frame <-> monotonic ns that every take is cut on, fed by
// whichever timecode backend the config names (sim, LTC, MTC, HID). The core decides here what
// a reading means: a TimelineTracker gates every reading (outliers never bend the line; a jump
// of the generator is a counted discontinuity; while a take records, a jump is held back and the
// clock free-runs on its last fit until the take ends), and the lock state follows the signal.

#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "daemon/core/fit_history.h"
#include "daemon/core/manifest.h"
#include "duet/base/clock.h"
#include "duet/base/timecode.h"
#include "duet/time/timeline.h"
#include "duet/drivers/device.h"

namespace duet {

enum class LockState {
  kNoSignal = 1,     // no timecode, and no fit to run on
  kAcquiring = 2,    // receiving, the fit not yet trusted
  kLocked = 3,
  kFreeRunning = 4,  // timecode lost (or a jump held back): running on the last fit
};
const char* LockStateName(LockState s);

struct HouseClockOptions {
  double tolerance_ms = 4;       // a reading earlier than the fit by more than this is an outlier
  // A reading later than the fit is a delivery latency up to half a frame; later still, its
  // label is wrong (a misdecoded or re-jammed frame is a whole frame off).
  int confirm = 5;               // agreeing off-line readings that make a real jump
  double signal_timeout_s = 0.5; // no reading this long: the signal is lost
  double window_s = 60;          // fit window
  // Arrival times (LTC, whose frame times come from their period's ALSA timestamp; MTC, HID)
  // are fitted by their lower envelope; stamped readings (the sim's generator) by a robust
  // line, and a late reading is then as suspect as an early one.
  TimestampKind timestamps = TimestampKind::kArrival;
};

struct HouseClockEvent {
  enum class Type { kLocked = 1, kFreeRunning = 2, kNoSignal = 3, kDiscontinuity = 4, kJumpHeld = 5 };
  Type type = Type::kLocked;
  MonoNs monotonic_ns = 0;
  int64_t house_frame = 0;  // on the line in force when it happened
  std::string detail;
};
const char* HouseClockEventName(HouseClockEvent::Type t);

struct HouseClockStats {
  TimelineStats timeline;
  int64_t readings = 0;
};

// Thread-safe.
class HouseClock final : public TimecodeOutput, public HouseTime {
 public:
  HouseClock(FrameRate rate, const Clock* clock, HouseClockOptions options = {});
  void PushTimecode(int64_t house_frame, MonoNs timestamp_ns) override;
  // The timecode source's kind of timestamps (before its first reading; later calls forget
  // the fit).
  void SetTimestampKind(TimestampKind kind);

  const FrameRate& rate() const { return rate_; }
  LockState lock() const;
  // Fractional house frame at monotonic time t; nullopt before the first fit.
  std::optional<double> FrameAt(MonoNs t) const override;
  std::optional<double> MonoOfFrame(double frame) const override;
  double drift_ppm() const;
  ClockFitRecord fit_record() const;
  // The fit as the reading of house frame `frame` left it (FitHistory::At); nullopt until a
  // later reading came, and once it is older than the fit window.
  std::optional<FitSnapshot> FitAt(int64_t frame) const;
  HouseClockStats stats() const;

  // While held (a take is recording), a confirmed jump does not replace the line.
  void SetHold(bool hold);
  // Notes lock-state changes since the last call (the studio's watchdog calls it a few times a
  // second) and returns every event since `*cursor`, advancing it.
  std::vector<HouseClockEvent> Poll(uint64_t* cursor);
  // Events with monotonic_ns in [from, to] (the recorder's take.json), at most the last 256.
  std::vector<HouseClockEvent> EventsBetween(MonoNs from, MonoNs to) const;

 private:
  LockState LockLocked(MonoNs now) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  ClockFitRecord FitRecordLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Record(HouseClockEvent::Type type, MonoNs at, std::string detail)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const FrameRate rate_;
  const Clock* clock_;
  HouseClockOptions options_ ABSL_GUARDED_BY(mu_);
  mutable std::mutex mu_;
  TimelineTracker tracker_ ABSL_GUARDED_BY(mu_);
  FitHistory history_ ABSL_GUARDED_BY(mu_);
  MonoNs last_reading_ns_ ABSL_GUARDED_BY(mu_) = 0;    // its arrival
  MonoNs last_timestamp_ns_ ABSL_GUARDED_BY(mu_) = 0;  // its own timestamp
  int64_t readings_ ABSL_GUARDED_BY(mu_) = 0;
  LockState reported_ ABSL_GUARDED_BY(mu_) = LockState::kNoSignal;
  std::deque<HouseClockEvent> events_ ABSL_GUARDED_BY(mu_);
  uint64_t first_event_seq_ ABSL_GUARDED_BY(mu_) = 0;  // sequence of events_.front()
};

}  // namespace duet
