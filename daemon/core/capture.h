#pragma once
// The core's side of every device stream and of house timecode: bounded pre-roll rings that
// devices push into, and the fitted clock maps that turn native timing into house time.
//
// Every timestamp passes a TimelineTracker gate before it reaches the stream's fit, so one
// outlier never bends it, and the fit's method follows the device's kind of timestamps (a
// lower envelope for arrival times, a robust line for stamps). Frame counters are renumbered
// into a continuous index (FrameIndexer), audio sample counts carried across overruns and
// re-opens (SampleIndexer), before anything else sees them.

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "daemon/core/fit_history.h"
#include "duet/time/frame_index.h"
#include "duet/time/sample_index.h"
#include "daemon/core/live_mic.h"
#include "daemon/core/manifest.h"
#include "duet/base/clock.h"
#include "duet/time/clock_fit.h"
#include "duet/base/ring.h"
#include "duet/base/timecode.h"
#include "duet/time/timeline.h"
#include "duet/drivers/device.h"

namespace duet {

ClockFitRecord ToRecord(const LinearMap& map, const FitQuality& q, FitMethod method);

// Called by CaptureStream when a device reports a fault. Thread-safe.
using FaultCallback = std::function<void(const std::string& device_id, const std::string& stream,
                                         const std::string& detail, bool lost)>;

struct StreamStats {
  uint64_t received = 0;
  uint64_t evicted = 0;       // pushed out of the pre-roll ring (normal while idle)
  uint64_t wrong_kind = 0;    // frames of another kind's type, dropped (a device bug)
  MonoNs last_arrival_ns = 0;
  bool lost = false;
  std::string fault;
  TimelineStats timeline;     // the clock fit's gate
  FrameIndexStats counter;    // frame streams: counter wraps and jumps renumbered
  SampleIndexStats samples;   // audio streams: overruns and re-opens, the samples they lost
  uint64_t relearned = 0;     // stamped frame streams: clock fits started afresh after the device came back
};

// The gate and fit a stream of this kind gets.
TimelineOptions StreamTimelineOptions(const StreamDescriptor& d, double fit_window_s);

// One device stream. Thread-safe: devices push from their threads, recorders and the status
// path read from theirs.
class CaptureStream final : public StreamOutput {
 public:
  // `preroll_s` sizes the ring; the clock fit keeps `fit_window_s` of observations.
  CaptureStream(StreamDescriptor descriptor, double preroll_s, double fit_window_s,
                const Clock* clock, FaultCallback on_fault);

  void PushImage(std::shared_ptr<const ImageFrame> frame) override;
  void PushMocap(std::shared_ptr<const MocapObjectsFrame> frame) override;
  void PushFace(std::shared_ptr<const FaceFrame> frame) override;
  void PushAudio(std::shared_ptr<const CapturedAudio> audio) override;
  void ReportFault(const std::string& detail, bool lost) override;

  const StreamDescriptor& descriptor() const { return descriptor_; }
  SharedRing<IndexedFrame>& frames() { return frames_; }
  SharedRing<CapturedAudio>& audio() { return audio_; }
  // Stream index (continuous frame index, or sample index) -> monotonic ns.
  std::optional<LinearMap> fit() const;
  ClockFitRecord fit_record() const;
  // The fit, the gate's and the counter's counts as the item of stream index `index` left them
  // (FitHistory::At); nullopt once that item is older than the ring.
  std::optional<FitSnapshot> FitAt(int64_t index) const;
  StreamStats stats() const;
  // While any take holds it, a jump of the stream's stamps is deferred and its line stays (the
  // TimelineTracker's hold). Recorders hold their audio streams: a sample counter runs on
  // through a step of its timestamps (the device re-anchors it after a real interruption), so
  // a line moved mid-take would shift the cut of the take's end against its start.
  void HoldLine(bool hold);
  // Audio streams with a main and a backup: which one the recording take holds live (its audio
  // writer writes it, the monitor reads it).
  LiveMicLedger& live_mic() { return live_mic_; }

 private:
  LiveMicLedger live_mic_;
  // Rings a frame the caller checked is of this stream's kind.
  void PushFrame(std::shared_ptr<const CapturedFrame> frame);
  // Counts (and logs once) a push whose type is not this stream's kind's; returns whether the
  // push may go on.
  bool Accepts(bool kind_matches, const char* pushed);
  // Feeds one timestamp to the gate; counts the arrival.
  void ObserveLocked(int64_t x, MonoNs y, bool* regained) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  FitSnapshot SnapshotLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void NotifyRegained(bool regained);
  // Rings audio periods the SampleIndexer placed (logging the break it decided, if any); returns
  // whether the stream came back with them.
  bool PushPlacedLocked(std::vector<std::shared_ptr<const CapturedAudio>> placed) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const StreamDescriptor descriptor_;
  const Clock* clock_;
  FaultCallback on_fault_;
  const FitMethod method_;
  SharedRing<IndexedFrame> frames_;
  SharedRing<CapturedAudio> audio_;
  mutable std::mutex mu_;
  TimelineTracker timeline_ ABSL_GUARDED_BY(mu_);
  int holds_ ABSL_GUARDED_BY(mu_) = 0;
  FrameIndexer indexer_ ABSL_GUARDED_BY(mu_);
  SampleIndexer samples_ ABSL_GUARDED_BY(mu_);  // audio streams: the device's count across its breaks
  SampleIndexStats logged_ ABSL_GUARDED_BY(mu_);  // the breaks already logged
  StreamStats stats_ ABSL_GUARDED_BY(mu_);
  FitHistory history_ ABSL_GUARDED_BY(mu_);
};

}  // namespace duet
