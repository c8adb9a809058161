#pragma once
// The core's side of every device stream and of house timecode: bounded pre-roll rings that
// devices push into, and the fitted clock maps that turn native timing into house time.

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "daemon/core/manifest.h"
#include "duet/base/clock.h"
#include "duet/base/clock_fit.h"
#include "duet/base/ring.h"
#include "duet/base/timecode.h"
#include "duet/drivers/device.h"

namespace duet {

ClockFitRecord ToRecord(const LinearMap& map, const FitQuality& q);

// Called by CaptureStream when a device reports a fault. Thread-safe.
using FaultCallback = std::function<void(const std::string& device_id, const std::string& stream,
                                         const std::string& detail, bool lost)>;

struct StreamStats {
  uint64_t received = 0;
  uint64_t evicted = 0;       // pushed out of the pre-roll ring (normal while idle)
  MonoNs last_arrival_ns = 0;
  bool lost = false;
  std::string fault;
};

// One device stream. Thread-safe: devices push from their threads, recorders and the status
// path read from theirs.
class CaptureStream final : public StreamOutput {
 public:
  // `preroll_s` sizes the ring; the clock fit keeps `fit_window_s` of observations.
  CaptureStream(StreamDescriptor descriptor, double preroll_s, double fit_window_s,
                const Clock* clock, FaultCallback on_fault);

  void PushFrame(std::shared_ptr<const CapturedFrame> frame) override;
  void PushAudio(std::shared_ptr<const CapturedAudio> audio) override;
  void ReportFault(const std::string& detail, bool lost) override;

  const StreamDescriptor& descriptor() const { return descriptor_; }
  SharedRing<CapturedFrame>& frames() { return frames_; }
  SharedRing<CapturedAudio>& audio() { return audio_; }
  // Native index (frame sequence or sample index) -> monotonic ns.
  std::optional<LinearMap> fit() const;
  ClockFitRecord fit_record() const;
  StreamStats stats() const;

 private:
  void Observe(int64_t x, MonoNs y);

  const StreamDescriptor descriptor_;
  const Clock* clock_;
  FaultCallback on_fault_;
  SharedRing<CapturedFrame> frames_;
  SharedRing<CapturedAudio> audio_;
  mutable std::mutex mu_;
  ClockFit fit_ ABSL_GUARDED_BY(mu_);
  StreamStats stats_ ABSL_GUARDED_BY(mu_);
};

}  // namespace duet
