#pragma once
// The one rule for when a take may start and stop. Every caller goes through here: the studio
// core (gRPC, the browser bridge and replay reach it through Studio), and duetctl, which checks
// the operator's `--after` with the same parser before sending it.
//
// Start: a label resolves to its frame count nearest now; it must not lie before the pre-roll
// and not more than `max_start_ahead_s` ahead. Without a label: the next frame after the lead.
//
// Stop: exactly one of a label (`--at`, exclusive stop frame), a positive duration after the
// start frame (`--after` seconds or frames) or "now". A label resolves to its frame count
// nearest now. The stop must be strictly after the start frame and at most `max_take_s` after
// it. A second stop may only bring the stop earlier (FAILED_PRECONDITION otherwise); a stop a
// writer has already passed is refused by the recorder (it knows what was written).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"

namespace duet {

inline constexpr int kMaxStartAheadS = 600;
inline constexpr double kDefaultMaxTakeS = 4 * 3600.0;
// A take's stop label resolves to the nearest day; beyond half a day that is ambiguous.
inline constexpr double kMaxMaxTakeS = 12 * 3600.0;

struct TakeTimeLimits {
  FrameRate rate;
  double preroll_s = 3.0;
  int default_lead_ms = 500;
  int max_start_ahead_s = kMaxStartAheadS;
  double max_take_s = kDefaultMaxTakeS;
};

// A duration after the take's start frame, as the operator wrote it.
struct StopAfter {
  std::optional<double> seconds;
  std::optional<int64_t> frames;
};

// "5", "5s", "2.5s" (seconds) or "150f" (house frames); positive and finite, else
// INVALID_ARGUMENT saying what was wrong.
absl::StatusOr<StopAfter> ParseStopAfter(std::string_view text);

// The start frame of a take started now (`now_frame`, fractional house frames).
absl::StatusOr<int64_t> ResolveStartFrame(const std::optional<std::string>& at_label, int lead_ms, double now_frame,
                                          const TakeTimeLimits& limits);

struct StopSpec {
  std::optional<std::string> at_label;
  StopAfter after;
  bool now = false;  // also when nothing else is set
};

struct ResolvedStop {
  int64_t frame = 0;
  bool now = false;  // "as soon as possible": the recorder may move it to the earliest frame still open
  bool unchanged = false;  // a stop "now" with an earlier stop already set: that one stands
};

// The stop frame of the recording take that started at `start_frame`. `current_stop` is the stop
// already set, if any; `now_frame` the house frame now (absent when unlocked; only a stop "now"
// needs it).
absl::StatusOr<ResolvedStop> ResolveStopFrame(const StopSpec& spec, int64_t start_frame,
                                              std::optional<int64_t> current_stop, std::optional<double> now_frame,
                                              const TakeTimeLimits& limits);

// "4 h", "90 min", "45 s": a limit as the messages name it.
std::string DurationText(double seconds);

}  // namespace duet
