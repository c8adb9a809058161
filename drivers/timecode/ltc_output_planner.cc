#include <cmath>

#include "duet/drivers/timecode_parsers.h"

namespace duet {
namespace {

// A boundary this far off (in samples) is pulled back by a sample a frame; nearer is noise in
// the playback clock's readings (a PCM's delay moves in steps of its period).
constexpr double kNudgeDeadband = 3;
constexpr int64_t kMaxNudge = 1;
// Readings before the playback clock is trusted (about half a second of them).
constexpr size_t kMinReadings = 50;

}  // namespace

LtcOutputPlanner::LtcOutputPlanner(int sample_rate, FrameRate house, double window_s)
    : sample_rate_(sample_rate),
      house_(house),
      // About one reading per frame written.
      playback_(static_cast<size_t>(window_s * house.fps()) + kMinReadings, 4, FitMethod::kRobust) {}

void LtcOutputPlanner::ObservePlayback(int64_t written, int64_t delay, int64_t now_ns) {
  playback_.Add(written - delay, now_ns);
}

std::optional<LtcOutputPlan> LtcOutputPlanner::Next(
    int64_t written, const std::function<std::optional<double>(double)>& mono_of_frame,
    const std::function<std::optional<double>(double)>& frame_at) {
  if (!playback_.map() || playback_.size() < kMinReadings) return std::nullopt;
  const LinearMap& pb = *playback_.map();  // output sample -> monotonic ns
  const double frame_samples = sample_rate_ / house_.fps();
  if (next_) {
    const auto t = mono_of_frame(static_cast<double>(*next_));
    if (!t) return std::nullopt;
    const double error = pb.Inverse(*t) - static_cast<double>(written);
    stats_.last_error_samples = error;
    if (std::abs(error) < frame_samples / 2) {
      LtcOutputPlan plan;
      plan.frame = *next_ % house_.frames_per_day();
      if (std::abs(error) >= kNudgeDeadband) {
        plan.hold = std::clamp<int64_t>(std::llround(error), -kMaxNudge, kMaxNudge);
        ++stats_.nudges;
      }
      next_ = *next_ + 1;
      ++stats_.frames;
      return plan;
    }
  }
  // (Re-)jam: the first house frame that starts after `written` plus half a frame.
  const auto f = frame_at(pb.Map(static_cast<double>(written) + frame_samples / 2));
  if (!f) return std::nullopt;
  const int64_t first = static_cast<int64_t>(std::ceil(*f));
  const auto t = mono_of_frame(static_cast<double>(first));
  if (!t) return std::nullopt;
  LtcOutputPlan plan;
  plan.frame = ((first % house_.frames_per_day()) + house_.frames_per_day()) % house_.frames_per_day();
  plan.hold = std::max<int64_t>(0, std::llround(pb.Inverse(*t) - static_cast<double>(written)));
  plan.rejam = next_.has_value();
  if (plan.rejam) ++stats_.rejams;
  next_ = first + 1;
  ++stats_.frames;
  return plan;
}

}  // namespace duet
