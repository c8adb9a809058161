#include "duet/time/cut.h"

#include <cmath>

namespace duet {

int64_t CeilDiv(__int128 a, __int128 b) {
  __int128 q = a / b;
  if ((a % b != 0) && ((a < 0) == (b < 0))) ++q;
  return static_cast<int64_t>(q);
}

namespace {
int64_t FloorDiv(__int128 a, __int128 b) {
  __int128 q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return static_cast<int64_t>(q);
}
}  // namespace

SlotGrid::SlotGrid(Rational stream_rate, FrameRate house)
    : rate_(stream_rate), num_(stream_rate.num * house.den()), den_(stream_rate.den * house.num()) {}

int64_t SlotGrid::FirstSlot(int64_t house_frame) const {
  return CeilDiv(static_cast<__int128>(house_frame) * num_, den_);
}

int64_t SlotGrid::SlotAt(double position) const {
  return std::llround(position * static_cast<double>(num_) / static_cast<double>(den_));
}

int64_t SlotGrid::HouseFrameOf(int64_t slot) const {
  return FloorDiv(static_cast<__int128>(slot) * den_, num_);
}

uint64_t SlotGrid::LogTimeNs(int64_t slot) const {
  return static_cast<uint64_t>(static_cast<__int128>(slot) * 1'000'000'000 * rate_.den / rate_.num);
}

SlotDecision DecideSlot(int64_t slot, int64_t start_slot, int64_t next_slot,
                        std::optional<int64_t> stop_slot) {
  if (stop_slot && slot >= *stop_slot) return {SlotAction::kPastStop, 0};
  if (slot < start_slot) return {SlotAction::kBeforeStart, 0};
  if (slot < next_slot) return {SlotAction::kDuplicate, 0};
  return {SlotAction::kWrite, slot - next_slot};
}

std::optional<int64_t> CutSample(const LinearMap& fit, double mono_ns) {
  if (!(fit.slope > 0)) return std::nullopt;
  return std::llround(fit.Inverse(mono_ns));
}

std::optional<int64_t> CutSampleOnLine(const AudioTimecodeLine& line, int64_t frame) {
  if (!(line.samples_per_frame > 0)) return std::nullopt;
  return std::llround(line.sample + static_cast<double>(frame - line.frame) * line.samples_per_frame);
}

std::optional<double> LineDisagreementNs(const AudioTimecodeLine& line, const LinearMap& fit,
                                         int64_t frame, double house_mono_ns) {
  if (!(line.samples_per_frame > 0) || !(fit.slope > 0)) return std::nullopt;
  const double x = line.sample + static_cast<double>(frame - line.frame) * line.samples_per_frame;
  return fit.Map(x) - house_mono_ns;
}

double TimecodeLineToleranceNs(const FrameRate& house) {
  return 0.5e9 * static_cast<double>(house.den()) / static_cast<double>(house.num());
}

int64_t ExpectedSamples(int64_t start, int64_t stop, int rate, const FrameRate& house) {
  if (stop <= start) return 0;
  return static_cast<int64_t>(static_cast<__int128>(stop - start) * rate * house.den() / house.num());
}

int64_t HouseFrameOfSample(int64_t start, int64_t sample, int rate, const FrameRate& house) {
  return start + static_cast<int64_t>(static_cast<__int128>(sample) * house.num() /
                                      (static_cast<__int128>(house.den()) * rate));
}

bool StreamLost(std::optional<double> stop_mono_ns, MonoNs now, MonoNs last_data_ns,
                double timeout_ns) {
  return stop_mono_ns && static_cast<double>(now) > *stop_mono_ns &&
         static_cast<double>(now - last_data_ns) > timeout_ns;
}

FramePlacement PlaceFrame(const StreamDescriptor& d, const CapturedFrame& f, double fitted, FrameRate house) {
  if (!d.timecode_placed || f.timecode_frame < 0) return {fitted};
  const double house_per_frame = house.fps() * static_cast<double>(d.rate.den) / static_cast<double>(d.rate.num);
  const double day = static_cast<double>(house.frames_per_day());
  double pos = static_cast<double>(f.timecode_frame) * house_per_frame;
  pos += std::round((fitted - pos) / day) * day;  // the day the fit says it is
  if (std::abs(pos - fitted) > 0.5 * house.fps()) return {fitted, false, true};
  return {pos, true, false};
}

}  // namespace duet
