#include "daemon/core/capture.h"

#include <cmath>

namespace duet {
namespace {

size_t RingCapacity(const StreamDescriptor& d, double preroll_s) {
  double per_second = d.rate.value();
  if (d.kind == StreamKind::kAudio) per_second /= 480.0;  // blocks, at the smallest period used
  return static_cast<size_t>(std::ceil(preroll_s * per_second)) + 16;
}

size_t FitPoints(const StreamDescriptor& d, double window_s) {
  double per_second = d.rate.value();
  if (d.kind == StreamKind::kAudio) per_second /= 480.0;
  return static_cast<size_t>(std::ceil(window_s * per_second)) + 2;
}

}  // namespace

ClockFitRecord ToRecord(const LinearMap& map, const FitQuality& q) {
  ClockFitRecord r;
  r.method = "lower_envelope";
  r.x0 = map.x0;
  r.y0_ns = map.y0;
  r.slope_ns = map.slope;
  r.fitted_rate_hz = map.slope != 0 ? 1e9 / map.slope : 0;
  r.residual_rms_ns = q.residual_rms;
  r.residual_max_ns = q.residual_max;
  r.points = q.points;
  return r;
}

CaptureStream::CaptureStream(StreamDescriptor descriptor, double preroll_s, double fit_window_s,
                             const Clock* clock, FaultCallback on_fault)
    : descriptor_(std::move(descriptor)),
      clock_(clock),
      on_fault_(std::move(on_fault)),
      frames_(descriptor_.kind == StreamKind::kAudio ? 1 : RingCapacity(descriptor_, preroll_s)),
      audio_(descriptor_.kind == StreamKind::kAudio ? RingCapacity(descriptor_, preroll_s) : 1),
      fit_(FitPoints(descriptor_, fit_window_s), 8) {}

void CaptureStream::Observe(int64_t x, MonoNs y) {
  bool regained = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    fit_.Add(x, y);
    ++stats_.received;
    stats_.last_arrival_ns = clock_->Now();
    if (stats_.lost) {
      stats_.lost = false;
      stats_.fault.clear();
      regained = true;
    }
  }
  if (regained && on_fault_) on_fault_(descriptor_.device_id, descriptor_.name, "stream resumed", false);
}

void CaptureStream::PushFrame(std::shared_ptr<const CapturedFrame> frame) {
  Observe(static_cast<int64_t>(frame->sequence), frame->timestamp_ns);
  frames_.Push(std::move(frame));
}

void CaptureStream::PushAudio(std::shared_ptr<const CapturedAudio> audio) {
  Observe(audio->first_sample, audio->timestamp_ns);
  audio_.Push(std::move(audio));
}

void CaptureStream::ReportFault(const std::string& detail, bool lost) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.fault = detail;
    stats_.lost = lost;
  }
  if (on_fault_) on_fault_(descriptor_.device_id, descriptor_.name, detail, lost);
}

std::optional<LinearMap> CaptureStream::fit() const {
  std::lock_guard<std::mutex> lock(mu_);
  return fit_.map();
}

ClockFitRecord CaptureStream::fit_record() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!fit_.map()) return {};
  return ToRecord(*fit_.map(), fit_.quality());
}

StreamStats CaptureStream::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  StreamStats s = stats_;
  s.evicted = descriptor_.kind == StreamKind::kAudio ? audio_.evicted() : frames_.evicted();
  return s;
}

}  // namespace duet
