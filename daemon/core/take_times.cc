#include "daemon/core/take_times.h"

#include <charconv>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace duet {

std::string DurationText(double seconds) {
  if (seconds >= 3600 && std::fmod(seconds, 3600) == 0) return absl::StrCat(seconds / 3600, " h");
  if (seconds >= 60 && std::fmod(seconds, 60) == 0) return absl::StrCat(seconds / 60, " min");
  return absl::StrCat(seconds, " s");
}

absl::StatusOr<StopAfter> ParseStopAfter(std::string_view text) {
  const std::string shown(text);
  std::string_view number = text;
  bool frames = false;
  if (!number.empty() && (number.back() == 'f' || number.back() == 's')) {
    frames = number.back() == 'f';
    number.remove_suffix(1);
  }
  if (number.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("--after '", shown, "': want seconds (5, 2.5s) or frames (150f)"));
  }
  StopAfter out;
  if (frames) {
    int64_t n = 0;
    auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), n);
    if (ec != std::errc() || end != number.data() + number.size()) {
      return absl::InvalidArgumentError(absl::StrCat("--after '", shown, "': frames must be a whole number (150f)"));
    }
    if (n <= 0) return absl::InvalidArgumentError(absl::StrCat("--after '", shown, "': must be positive"));
    out.frames = n;
    return out;
  }
  double s = 0;
  auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), s);
  if (ec != std::errc() || end != number.data() + number.size() || !std::isfinite(s)) {
    return absl::InvalidArgumentError(absl::StrCat("--after '", shown, "': want seconds (5, 2.5s) or frames (150f)"));
  }
  if (s <= 0) return absl::InvalidArgumentError(absl::StrCat("--after '", shown, "': must be positive"));
  out.seconds = s;
  return out;
}

absl::StatusOr<int64_t> ResolveStartFrame(const std::optional<std::string>& at_label, int lead_ms, double now_frame,
                                          const TakeTimeLimits& limits) {
  const double fps = limits.rate.fps();
  if (!at_label) {
    const int lead = lead_ms > 0 ? lead_ms : limits.default_lead_ms;
    return static_cast<int64_t>(std::ceil(now_frame + lead * fps / 1000.0));
  }
  auto tc = Timecode::Parse(*at_label, limits.rate);
  if (!tc.ok()) return tc.status();
  // The label's frame count nearest now: 00:00:01:00 said at 23:59:59:00 is tomorrow's.
  const int64_t start = Timecode::NearestFrameCount(tc->frames(), now_frame, limits.rate);
  const double earliest = now_frame - limits.preroll_s * fps + 2;
  if (static_cast<double>(start) < earliest) {
    return absl::InvalidArgumentError(absl::StrCat("start ", *at_label, " is before the pre-roll"));
  }
  // A label far ahead is a mistake (or yesterday's time said after noon), not a take to hold
  // the studio for.
  if (static_cast<double>(start) > now_frame + limits.max_start_ahead_s * fps) {
    return absl::InvalidArgumentError(absl::StrCat("start ", *at_label, " is more than ",
                                                   DurationText(limits.max_start_ahead_s), " ahead (or long past)"));
  }
  return start;
}

absl::StatusOr<ResolvedStop> ResolveStopFrame(const StopSpec& spec, int64_t start_frame,
                                              std::optional<int64_t> current_stop, std::optional<double> now_frame,
                                              const TakeTimeLimits& limits) {
  const int given = (spec.at_label ? 1 : 0) + (spec.after.seconds || spec.after.frames ? 1 : 0) + (spec.now ? 1 : 0);
  if (given > 1 || (spec.after.seconds && spec.after.frames)) {
    return absl::InvalidArgumentError("a stop is one of: a timecode (at), a time after the start (after), or now");
  }
  const double fps = limits.rate.fps();
  const std::string start_label = Timecode::OfFrameCount(start_frame, limits.rate).ToString();
  const int64_t max_frames = static_cast<int64_t>(std::floor(limits.max_take_s * fps));
  ResolvedStop out;
  if (spec.at_label) {
    auto tc = Timecode::Parse(*spec.at_label, limits.rate);
    if (!tc.ok()) return tc.status();
    // The label nearest now (nearest the start when unlocked): a label said just before
    // midnight for just after it means the next day, one at the take's own start means the start.
    const double near = now_frame ? *now_frame : static_cast<double>(start_frame);
    out.frame = Timecode::NearestFrameCount(tc->frames(), near, limits.rate);
    if (out.frame <= start_frame) {
      return absl::InvalidArgumentError(absl::StrCat("stop ", *spec.at_label, " is not after the take's start ",
                                                     start_label, " (the stop frame is exclusive)"));
    }
  } else if (spec.after.seconds || spec.after.frames) {
    if (spec.after.frames) {
      if (*spec.after.frames <= 0) return absl::InvalidArgumentError("after: the frames must be positive");
      if (*spec.after.frames > max_frames) {
        return absl::InvalidArgumentError(absl::StrCat("after ", *spec.after.frames, " frames is more than the longest take (max_take_s ",
                                                       DurationText(limits.max_take_s), ")"));
      }
      out.frame = start_frame + *spec.after.frames;
    } else {
      const double s = *spec.after.seconds;
      if (!std::isfinite(s) || s <= 0) return absl::InvalidArgumentError("after: the seconds must be positive");
      if (s > limits.max_take_s) {
        return absl::InvalidArgumentError(absl::StrCat("after ", s, " s is more than the longest take (max_take_s ",
                                                       DurationText(limits.max_take_s), ")"));
      }
      // At least one frame: a positive duration never stops on the start.
      out.frame = start_frame + std::max<int64_t>(1, std::llround(s * fps));
    }
  } else {
    if (!now_frame) return absl::UnavailableError("house timecode is not locked");
    out.now = true;
    out.frame = std::max<int64_t>(static_cast<int64_t>(std::ceil(*now_frame)), start_frame + 1);
    if (current_stop && out.frame >= *current_stop) {
      out.frame = *current_stop;  // its stop is already upon us
      out.unchanged = true;
      return out;
    }
    return out;  // "now" is never beyond the longest take: the watchdog stops it first
  }
  if (out.frame - start_frame > max_frames) {
    return absl::InvalidArgumentError(absl::StrCat("stop ", Timecode::OfFrameCount(out.frame, limits.rate).ToString(),
                                                   " is more than the longest take (max_take_s ", DurationText(limits.max_take_s),
                                                   ") after the start ", start_label));
  }
  if (current_stop && out.frame >= *current_stop) {
    return absl::FailedPreconditionError(absl::StrCat("the take already stops at ",
                                                      Timecode::OfFrameCount(*current_stop, limits.rate).ToString(),
                                                      "; a second stop may only be earlier"));
  }
  return out;
}

}  // namespace duet
