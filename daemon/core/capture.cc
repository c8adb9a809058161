#include "daemon/core/capture.h"

#include <algorithm>
#include <cmath>

#include "spdlog/spdlog.h"

namespace duet {
namespace {

// A stream's nominal period: 1e9 * den / num, as the drivers compute it.
double NsPerCount(const Rational& rate) {
  return rate.num > 0 ? 1e9 * static_cast<double>(rate.den) / static_cast<double>(rate.num) : 1e18;
}

// Audio arrives in periods; the smallest period any backend uses sizes the ring and the fit.
constexpr double kSmallestPeriodFrames = 480;

double ItemsPerSecond(const StreamDescriptor& d) {
  double per_second = d.rate.value();
  if (d.kind == StreamKind::kAudio) per_second /= kSmallestPeriodFrames;
  return per_second;
}

size_t RingCapacity(const StreamDescriptor& d, double preroll_s) {
  return static_cast<size_t>(std::ceil(preroll_s * ItemsPerSecond(d))) + 16;
}

const char* MethodName(FitMethod m) {
  switch (m) {
    case FitMethod::kLowerEnvelope: return "lower_envelope";
    case FitMethod::kLeastSquares: return "least_squares";
    case FitMethod::kRobust: return "robust";
  }
  return "unknown";
}

}  // namespace

ClockFitRecord ToRecord(const LinearMap& map, const FitQuality& q, FitMethod method) {
  ClockFitRecord r;
  r.method = MethodName(method);
  r.x0 = map.x0;
  r.y0_ns = map.y0;
  r.slope_ns = map.slope;
  r.fitted_rate_hz = map.slope != 0 ? 1e9 / map.slope : 0;
  r.residual_rms_ns = q.residual_rms;
  r.residual_max_ns = q.residual_max;
  r.points = q.points;
  return r;
}

TimelineOptions StreamTimelineOptions(const StreamDescriptor& d, double fit_window_s) {
  TimelineOptions o;
  const double rate = std::max(d.rate.value(), 1e-9);
  o.nominal_slope = 1e9 / rate;  // ns per frame, or per sample
  const double item_ns = 1e9 / ItemsPerSecond(d);
  // Stamped times jitter both ways around the line: 4 ms off either way is an outlier. Arrival
  // times are late by a varying latency, so an early one is the better reading, not a suspect:
  // the lower envelope must be free to move down to it (a gate that refused it would keep a
  // line fitted on late readings, from a loaded start-up, for good). Only readings a couple of
  // periods off either way are refused.
  if (d.timestamps == TimestampKind::kStamped) {
    o.tolerance = 4e6;
    o.late_tolerance = o.tolerance;
  } else {
    o.tolerance = std::max(20e6, 2 * item_ns);
    o.late_tolerance = o.tolerance;
  }
  o.confirm = 5;
  // A run of late arrivals is a reader kept waiting (the CPU busy, then a burst): a second of it
  // before the line moves, or frames would be mapped twice onto a slot when it moves back.
  if (d.timestamps == TimestampKind::kArrival) {
    o.late_confirm = static_cast<int>(std::max(10.0, std::ceil(ItemsPerSecond(d))));
  }
  o.trust_after = 8;
  o.max_points = static_cast<size_t>(std::ceil(fit_window_s * ItemsPerSecond(d))) + 2;
  o.refit_every = 8;
  o.method = d.timestamps == TimestampKind::kStamped ? FitMethod::kRobust : FitMethod::kLowerEnvelope;
  return o;
}

CaptureStream::CaptureStream(StreamDescriptor descriptor, double preroll_s, double fit_window_s,
                             const Clock* clock, FaultCallback on_fault)
    : descriptor_(std::move(descriptor)),
      clock_(clock),
      on_fault_(std::move(on_fault)),
      method_(StreamTimelineOptions(descriptor_, fit_window_s).method),
      frames_(descriptor_.kind == StreamKind::kAudio ? 1 : RingCapacity(descriptor_, preroll_s)),
      audio_(descriptor_.kind == StreamKind::kAudio ? RingCapacity(descriptor_, preroll_s) : 1),
      timeline_(StreamTimelineOptions(descriptor_, fit_window_s)),
      indexer_(descriptor_.counter_bits, NsPerCount(descriptor_.rate), descriptor_.timestamps),
      samples_(NsPerCount(descriptor_.rate)),
      history_(RingCapacity(descriptor_, preroll_s)) {}

void CaptureStream::ObserveLocked(int64_t x, MonoNs y, bool* regained) {
  timeline_.Add(x, y);
  if (stats_.lost) {
    stats_.lost = false;
    stats_.fault.clear();
    *regained = true;
  }
}

FitSnapshot CaptureStream::SnapshotLocked() const {
  FitSnapshot s;
  if (timeline_.map()) s.fit = ToRecord(*timeline_.map(), timeline_.quality(), method_);
  s.timeline = timeline_.stats();
  s.counter = indexer_.stats();
  return s;
}

void CaptureStream::NotifyRegained(bool regained) {
  if (regained && on_fault_) on_fault_(descriptor_.device_id, descriptor_.name, "stream resumed", false);
}

bool CaptureStream::Accepts(bool kind_matches, const char* pushed) {
  if (kind_matches) return true;
  std::lock_guard<std::mutex> lock(mu_);
  if (stats_.wrong_kind++ == 0) {
    spdlog::error("{}: {} device pushed a {} frame into a {} stream; dropped", descriptor_.name,
                  descriptor_.device_id, pushed, StreamKindName(descriptor_.kind));
  }
  return false;
}

void CaptureStream::PushImage(std::shared_ptr<const ImageFrame> frame) {
  const StreamKind k = descriptor_.kind;
  if (Accepts(k == StreamKind::kColor || k == StreamKind::kDepth, "image")) PushFrame(std::move(frame));
}

void CaptureStream::PushMocap(std::shared_ptr<const MocapObjectsFrame> frame) {
  if (Accepts(descriptor_.kind == StreamKind::kMocap, "mocap")) PushFrame(std::move(frame));
}

void CaptureStream::PushFace(std::shared_ptr<const FaceFrame> frame) {
  if (Accepts(descriptor_.kind == StreamKind::kFace, "face")) PushFrame(std::move(frame));
}

void CaptureStream::PushFrame(std::shared_ptr<const CapturedFrame> frame) {
  bool regained = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.received;
    stats_.last_arrival_ns = clock_->Now();
    // Pushed under the lock so the ring holds frames in index order.
    for (IndexedFrame& f : indexer_.Add(std::move(frame), timeline_.map())) {
      ObserveLocked(f.index, f.frame->timestamp_ns, &regained);
      history_.Add(f.index, SnapshotLocked());
      frames_.Push(std::make_shared<const IndexedFrame>(std::move(f)));
    }
  }
  NotifyRegained(regained);
}

void CaptureStream::PushAudio(std::shared_ptr<const CapturedAudio> audio) {
  if (!Accepts(descriptor_.kind == StreamKind::kAudio, "audio")) return;
  bool regained = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.received;
    stats_.last_arrival_ns = clock_->Now();
    regained = PushPlacedLocked(samples_.Add(std::move(audio)));
  }
  NotifyRegained(regained);
}

bool CaptureStream::PushPlacedLocked(std::vector<std::shared_ptr<const CapturedAudio>> placed) {
  const SampleIndexStats& now = samples_.stats();
  if (now.overruns != logged_.overruns) {
    spdlog::warn("{}: overrun, {} samples lost", descriptor_.name, samples_.last_lost());
  } else if (now.restarts != logged_.restarts && samples_.last_lost() > 0) {
    spdlog::info("{}: opened again, {} samples away", descriptor_.name, samples_.last_lost());
  }
  logged_ = now;
  // Pushed under the lock so the ring holds periods in index order.
  bool regained = false;
  for (auto& a : placed) {
    ObserveLocked(a->first_sample, a->timestamp_ns, &regained);
    history_.Add(a->first_sample, SnapshotLocked());
    audio_.Push(std::move(a));
  }
  return regained;
}

void CaptureStream::ReportFault(const std::string& detail, bool lost) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    // A frame device that went away and came back (a re-plugged camera) restarts with a phase of
    // its own: its stamps are learnt afresh rather than bent onto the line from before. Audio
    // keeps its line: its sample count is carried across the break (SampleIndexer).
    if (stats_.lost && !lost && descriptor_.kind != StreamKind::kAudio && descriptor_.timestamps == TimestampKind::kStamped) {
      timeline_.Reset();
      ++stats_.relearned;
    }
    // Periods an overrun held are placed on what came: no more follow until the device is back.
    if (lost && descriptor_.kind == StreamKind::kAudio) PushPlacedLocked(samples_.Flush());
    stats_.fault = detail;
    stats_.lost = lost;
  }
  if (on_fault_) on_fault_(descriptor_.device_id, descriptor_.name, detail, lost);
}

void CaptureStream::HoldLine(bool hold) {
  std::lock_guard<std::mutex> lock(mu_);
  holds_ = std::max(0, holds_ + (hold ? 1 : -1));
  timeline_.set_hold(holds_ > 0);
}

std::optional<LinearMap> CaptureStream::fit() const {
  std::lock_guard<std::mutex> lock(mu_);
  return timeline_.map();
}

ClockFitRecord CaptureStream::fit_record() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!timeline_.map()) return {};
  return ToRecord(*timeline_.map(), timeline_.quality(), method_);
}

std::optional<FitSnapshot> CaptureStream::FitAt(int64_t index) const {
  std::lock_guard<std::mutex> lock(mu_);
  return history_.At(index);
}

StreamStats CaptureStream::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  StreamStats s = stats_;
  s.evicted = descriptor_.kind == StreamKind::kAudio ? audio_.evicted() : frames_.evicted();
  s.timeline = timeline_.stats();
  s.counter = indexer_.stats();
  s.samples = samples_.stats();
  return s;
}

}  // namespace duet
