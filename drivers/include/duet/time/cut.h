#pragma once
// The pure decisions of cutting a take out of its streams: which slot a frame lands in, which
// device sample a cut falls on, how many samples an exact take holds, when a silent stream
// counts as lost. No I/O, no clock reads; the recorder applies them.
//
// Slots: a frame stream at rate r under house rate R has slot k at house position k * R / r.
// A frame belongs to the slot nearest the house position its clock fit gives it; a take from
// house frame S to the exclusive stop E holds slots [ceil(S * r / R), ceil(E * r / R)), so the
// count never depends on when a command arrived.

#include <cstdint>
#include <optional>

#include "duet/base/clock.h"
#include "duet/time/clock_fit.h"
#include "duet/base/timecode.h"
#include "duet/drivers/device.h"

namespace duet {

// ceil(a / b) for b != 0, exact in 128 bits.
int64_t CeilDiv(__int128 a, __int128 b);

class SlotGrid {
 public:
  SlotGrid() = default;
  SlotGrid(Rational stream_rate, FrameRate house);

  // The first slot at or after house frame `house_frame`.
  int64_t FirstSlot(int64_t house_frame) const;
  // The slot nearest house position `position` (fractional house frames).
  int64_t SlotAt(double position) const;
  // The house frame slot `slot` falls in.
  int64_t HouseFrameOf(int64_t slot) const;
  // The slot's time at the stream's rate, in ns since midnight (MCAP log time).
  uint64_t LogTimeNs(int64_t slot) const;

 private:
  Rational rate_{1, 1};
  int64_t num_ = 1, den_ = 1;  // stream rate / house rate
};

// Where a frame goes on the house line: by the device's own timecode where the stream carries
// one (`timecode_placed`: a jammed phone, whose timecode is the house's and exact where arrival
// times jitter) that agrees with the clock fit's position `fitted` within half a second, else at
// `fitted`. The one placement the recorder and the live monitor share.
struct FramePlacement {
  double position = 0;            // fractional house frames
  bool by_timecode = false;
  bool timecode_refused = false;  // the timecode disagreed with the fit by more than half a second
};
FramePlacement PlaceFrame(const StreamDescriptor& stream, const CapturedFrame& frame, double fitted, FrameRate house);

enum class SlotAction {
  kBeforeStart = 1,  // pre-roll: not part of the take
  kWrite = 2,        // the next slot (with `missing` empty slots before it)
  kDuplicate = 3,    // a second frame for a slot already written
  kPastStop = 4,     // at or past the stop: the stream is complete
};
struct SlotDecision {
  SlotAction action = SlotAction::kBeforeStart;
  int64_t missing = 0;
};
// `next_slot` is the first slot not yet written; `stop_slot` is set once the stop is known.
SlotDecision DecideSlot(int64_t slot, int64_t start_slot, int64_t next_slot,
                        std::optional<int64_t> stop_slot);

// The device sample that `fit` (sample index -> monotonic ns) puts at `mono_ns`; nullopt for a
// degenerate fit. Which fit to use (one the data past the cut has settled) is the caller's
// choice: the recorder's SettledFits.
std::optional<int64_t> CutSample(const LinearMap& fit, double mono_ns);

// The device sample under the first bit of house frame `frame` by the stream's own timecode line
// (LTC on an input of the microphones' interface); nullopt for a degenerate line. The cut is then
// on the interface's own sample clock: no timestamp enters it.
std::optional<int64_t> CutSampleOnLine(const AudioTimecodeLine& line, int64_t frame);

// How far (ns) the stream's timecode line puts house frame `frame` from the house clock's time
// for it (`house_mono_ns`), read through the stream's clock fit. nullopt when `line` or `fit` is
// degenerate.
std::optional<double> LineDisagreementNs(const AudioTimecodeLine& line, const LinearMap& fit,
                                         int64_t frame, double house_mono_ns);
// The largest disagreement at which the stream's LTC is taken for the house's: half a frame. The
// same generator on both inputs agrees within the timestamps' errors, and those can step by
// milliseconds (a driver that re-anchors its clock) while the line, on the sample clock, does
// not; a line half a frame off or more labels frames differently from the house: another
// generator or a miswired input, and the cut then goes by the clock fit.
double TimecodeLineToleranceNs(const FrameRate& house);

// Samples an exact take from house frame `start` to the exclusive `stop` holds at `rate` Hz.
int64_t ExpectedSamples(int64_t start, int64_t stop, int rate, const FrameRate& house);
// The house frame that sample `sample` of a take starting at house frame `start` falls in (the
// inverse of ExpectedSamples, floored): where a live-mic switch or a stream's first data lies.
int64_t HouseFrameOfSample(int64_t start, int64_t sample, int rate, const FrameRate& house);

// Whether a stream counts as lost: the stop frame's time (`stop_mono_ns`, once known) has
// passed and nothing has arrived for `timeout_ns`. A live stream that is merely slow, or still
// settling its cut, is waited for.
bool StreamLost(std::optional<double> stop_mono_ns, MonoNs now, MonoNs last_data_ns,
                double timeout_ns);

}  // namespace duet
