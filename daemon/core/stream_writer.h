#pragma once
// What the take recorder schedules: one writer per capture stream, polled on its own thread.
// A writer decides what of its stream belongs in the take (the cut, the gaps, the drops) and
// hands it to its files' sinks (daemon/bundle/stream_sink.h); the recorder (recorder.h) only
// drives writers, sets the stop and gathers their manifest records.

#include <atomic>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "daemon/core/capture.h"
#include "daemon/core/house_clock.h"
#include "daemon/core/manifest.h"

namespace duet {

// Chunks, WAV headers and the manifest reach the disk this often: a crash loses less than this
// plus one writer poll.
inline constexpr int64_t kFlushPeriodNs = 500 * kNsPerMs;

// Shared by all writers of one take. Read-mostly; the stop frame is set once.
struct TakeTiming {
  FrameRate house;
  HouseClock* clock_map = nullptr;
  int64_t start_frame = 0;
  int64_t start_utc_ns = 0;
  // Set once by SetStop. Writers read it after draining their ring: whatever they drained
  // arrived before the stop was decided, so none of it can lie past the stop frame.
  const std::atomic<int64_t>* stop = nullptr;
  double timeout_ns = 2e9;
  std::optional<int64_t> stop_frame() const {
    const int64_t v = stop != nullptr ? stop->load(std::memory_order_acquire) : -1;
    return v >= 0 ? std::optional<int64_t>(v) : std::nullopt;
  }
};

// The smallest house frame >= `from` where `ok` (monotonic: false, then true from some frame on).
template <typename Pred>
int64_t FirstFrameWhere(int64_t from, Pred ok) {
  if (ok(from)) return from;
  int64_t step = 1;
  while (!ok(from + step)) {
    if (step > (int64_t{1} << 40)) return from + step;
    step *= 2;
  }
  int64_t lo = from + step / 2, hi = from + step;  // ok(hi), !ok(lo)
  while (hi - lo > 1) {
    const int64_t mid = lo + (hi - lo) / 2;
    (ok(mid) ? hi : lo) = mid;
  }
  return hi;
}

// Not thread-safe: the recorder holds the writer's slot lock around every call.
class StreamWriter {
 public:
  explicit StreamWriter(CaptureStream* stream) : stream_(stream), stats_at_open_(stream->stats()) {}
  virtual ~StreamWriter() = default;
  // Moves newly captured data into the files.
  virtual absl::Status Poll(const TakeTiming& t, MonoNs now) = 0;
  virtual bool done(const TakeTiming& t) const = 0;
  // The first house frame a stop may still be set at: nothing at or after it is written yet.
  virtual int64_t EarliestStop(const TakeTiming& t) const = 0;
  virtual absl::Status Flush() = 0;
  virtual absl::Status Close() = 0;
  // Recovery after a write error: make what is on disk as readable as possible.
  virtual void Salvage() = 0;
  virtual void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const = 0;
  // Where the device's own data began in the take (first_frame -1 while none has come).
  virtual StreamStartRecord StartRecord(const TakeTiming& t) const = 0;
  // Live-microphone switches so far (audio writers only).
  virtual void FillLiveMic(std::vector<LiveMicRecord>* out) const {}
  // The SHA-256 of `rel_file` as hashed while it was written, once closed; nullopt when it must
  // be read back (a BWF, whose header is rewritten in place).
  virtual std::optional<std::string> WrittenSha256(const std::string& rel_file) const { return std::nullopt; }

  const StreamDescriptor& stream_descriptor() const { return stream_->descriptor(); }

 protected:
  // Called after each ring read with how many items it brought. A stream counts as lost once
  // the stop frame has passed and it has sent nothing for the device timeout (a live stream
  // that is merely slow, or still settling its cut, is waited for).
  bool LostAfterStop(const TakeTiming& t, std::optional<int64_t> stop_frame, MonoNs now, size_t new_items);
  // Called for each item written (stream index `index`): the fit as the take's items left it.
  void NoteFit(int64_t index);
  // The clock fit's record, with what its gate and the counter did during the take: as the
  // last item written left them, so the record follows from the items alone (replay); the fit as
  // it stands now for a stream that wrote nothing.
  void FillFit(StreamRecord* r) const;
  // A record with the stream's own fields (actor, device, rate) for `name` in `file`.
  StreamRecord NewRecord(std::string name, std::string kind, std::string file) const;
  // What every writer records the same way: its gaps, drops and clock fit.
  void FinishRecord(StreamRecord* r) const;

  CaptureStream* stream_;
  const StreamStats stats_at_open_;
  MonoNs last_data_ns_ = 0;
  std::optional<FitSnapshot> first_fit_, last_fit_;  // after the first and the last item written
  std::vector<GapRecord> gaps_;
  std::map<std::string, int64_t> drops_;
};

}  // namespace duet
