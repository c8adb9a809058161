#include "daemon/core/monitor.h"

#include <soxr.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "duet/time/cut.h"
#include "spdlog/spdlog.h"

namespace duet {

struct LiveMonitor::Resampler {
  explicit Resampler(int in_rate) {
    const soxr_io_spec_t io = soxr_io_spec(SOXR_INT32_I, SOXR_INT16_I);
    const soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);
    soxr_error_t err = nullptr;
    soxr = soxr_create(in_rate, kListenRate, 1, &err, &io, &q, nullptr);
    ratio = static_cast<double>(kListenRate) / in_rate;
  }
  ~Resampler() {
    if (soxr != nullptr) soxr_delete(soxr);
  }
  Resampler(const Resampler&) = delete;
  Resampler& operator=(const Resampler&) = delete;
  // Resamples `n` samples; the output so far (soxr keeps its filter's history).
  std::vector<int16_t> Process(const int32_t* in, size_t n) {
    std::vector<int16_t> out(static_cast<size_t>(std::ceil(static_cast<double>(n) * ratio)) + 64);
    size_t idone = 0, odone = 0;
    if (soxr == nullptr || soxr_process(soxr, in, n, &idone, out.data(), out.size(), &odone) != nullptr) odone = 0;
    out.resize(odone);
    return out;
  }
  soxr_t soxr = nullptr;
  double ratio = 1.0 / 3;
  int64_t out_total = 0;  // samples produced
};

LiveMonitor::LiveMonitor(std::vector<CaptureStream*> streams, const HouseClock* house, const TimecodeDevice* source,
                         const Clock* clock, MonitorOptions options)
    : house_(house),
      source_(source),
      clock_(clock),
      options_(options),
      meters_(clock, options.slow_limit_ns),
      timecode_(clock, options.slow_limit_ns),
      audio_(clock, options.slow_limit_ns),
      mocap_(clock, options.slow_limit_ns),
      encoder_(options.preview_width) {
  std::set<std::string> actors;
  for (CaptureStream* s : streams) {
    const StreamDescriptor& d = s->descriptor();
    if (!d.actor.empty()) actors.insert(d.actor);
    switch (d.kind) {
      case StreamKind::kAudio: {
        AudioTap t;
        t.stream = s;
        taps_.push_back(std::move(t));
        break;
      }
      case StreamKind::kColor:
      case StreamKind::kDepth:
      case StreamKind::kFace: {
        FrameTap t;
        t.stream = s;
        face_taps_[d.actor].push_back(std::move(t));
        if (face_.count(d.actor) == 0) face_[d.actor] = std::make_unique<FanOut<FaceItem>>(clock, options.slow_limit_ns);
        break;
      }
      case StreamKind::kMocap: {
        if (mocap_tap_) {
          spdlog::warn("monitor: watching mocap stream {}, not {} as well", mocap_tap_->stream->descriptor().name, d.name);
          break;
        }
        FrameTap t;
        t.stream = s;
        mocap_tap_ = std::move(t);
        break;
      }
    }
  }
  actors_.assign(actors.begin(), actors.end());
  thread_ = std::thread([this] { Run(); });
  pictures_ = std::thread([this] { RunPictures(); });
}

FanOut<FaceItem>* LiveMonitor::face(const std::string& actor) {
  auto it = face_.find(actor);
  return it == face_.end() ? nullptr : it->second.get();
}

std::vector<std::string> LiveMonitor::face_actors() const {
  std::vector<std::string> out;
  for (const auto& [actor, hub] : face_) out.push_back(actor);
  return out;
}

LiveMonitor::~LiveMonitor() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  clock_->NotifyAll(cv_);
  if (thread_.joinable()) thread_.join();
  if (pictures_.joinable()) pictures_.join();
}

void LiveMonitor::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    clock_->WaitUntil(lock, cv_, clock_->Now() + int64_t{options_.poll_ms} * kNsPerMs);
    if (stopping_) break;
    lock.unlock();
    const bool meters = meters_.subscribers() > 0, listen = audio_.subscribers() > 0;
    if (meters || listen) {
      PollAudio(meters, listen);
    } else if (meters_running_) {
      // Nobody watches: forget the taps' state, start afresh at the newest data next time.
      for (AudioTap& t : taps_) {
        t.meters.reset();
        t.listen.clear();
        t.held.clear();
        t.started = false;
      }
      meters_running_ = false;
    }
    const MonoNs now = clock_->Now();
    if (timecode_.subscribers() > 0 && now >= next_timecode_ns_) {
      next_timecode_ns_ = now + 100 * kNsPerMs;
      TimecodeUpdate u;
      u.capture_ns = now;
      u.lock = house_->lock();
      u.drift_ppm = house_->drift_ppm();
      if (auto f = house_->FrameAt(now)) u.house_frame = static_cast<int64_t>(std::floor(*f));
      if (source_ != nullptr) {
        u.source = source_->info().backend;
        u.source_level_dbfs = source_->SignalLevelDbfs();
      }
      timecode_.Publish(u);
    }
    lock.lock();
  }
}

void LiveMonitor::PollAudio(bool meters, bool listen) {
  meters_running_ = true;
  for (AudioTap& t : taps_) {
    const StreamDescriptor& d = t.stream->descriptor();
    if (!t.started) {
      // From what arrives next: a watcher wants the level now, not the pre-roll's.
      uint64_t skipped = 0;
      t.cursor = t.stream->audio().oldest_seq();
      (void)t.stream->audio().ReadFrom(&t.cursor, &skipped);
      t.started = true;
      continue;
    }
    // Listening needs the live-mic decision too, so the meters run for either.
    if (t.meters == nullptr) {
      t.meters = std::make_unique<MeterAccumulator>(static_cast<int>(d.rate.num / d.rate.den), d.channel_names);
    }
    if (!listen) t.listen.clear();
    uint64_t missed = 0;
    const auto blocks = t.stream->audio().ReadFrom(&t.cursor, &missed);
    const auto fit = t.stream->fit();
    for (const auto& b : blocks) {
      const std::vector<int32_t> values = b->Int32Samples();  // the levels' and the listener's
      {
        for (const MeterWindow& w : t.meters->Feed(values.data(), b->channels, b->frames(), b->first_sample)) {
          if (!meters) continue;
          MeterUpdate u;
          u.actor = d.actor;
          u.samples = w.samples;
          u.first_sample = w.first_sample;
          u.mics = w.mics;
          u.capture_ns = fit ? static_cast<MonoNs>(fit->Map(static_cast<double>(w.first_sample))) : b->timestamp_ns;
          if (auto f = house_->FrameAt(u.capture_ns)) u.house_frame = static_cast<int64_t>(std::floor(*f));
          t.held.emplace_back(std::move(u), clock_->Now());
        }
        if (!meters) t.held.clear();
      }
      if (listen) Listen(t, *b, values, fit);
    }
    ReleaseHeld(t, clock_->Now());
  }
}

void LiveMonitor::ReleaseHeld(AudioTap& t, MonoNs now) {
  while (!t.held.empty()) {
    MeterUpdate& u = t.held.front().first;
    std::string mic;
    const LiveMicLedger::Verdict v = t.stream->live_mic().At(u.first_sample, &mic);
    if (v == LiveMicLedger::Verdict::kNotYet && now - t.held.front().second < kLiveMicHoldNs) return;
    if (v != LiveMicLedger::Verdict::kNoTake) {
      for (MicMeterReading& r : u.mics) r.live = r.mic == mic;
    }
    meters_.Publish(u);
    t.held.pop_front();
  }
}

void LiveMonitor::Listen(AudioTap& t, const CapturedAudio& b, const std::vector<int32_t>& values,
                         const std::optional<LinearMap>& fit) {
  const StreamDescriptor& d = t.stream->descriptor();
  const int rate = static_cast<int>(d.rate.num / d.rate.den);
  const size_t channels = std::min<size_t>(d.channel_names.size(), static_cast<size_t>(b.channels));
  // A gap restarts the resamplers, so a chunk's first sample is where its position says.
  if (t.listen.size() != channels || b.first_sample != t.listen_next) {
    t.listen.clear();
    for (size_t c = 0; c < channels; ++c) t.listen.push_back(std::make_shared<Resampler>(rate));
    t.listen_origin = b.first_sample;
  }
  t.listen_next = b.first_sample + b.frames();
  // The recording take's choice where it has judged these samples, else the monitor's own.
  std::string live = t.meters != nullptr ? t.meters->live() : "";
  if (std::string recorded; t.stream->live_mic().At(b.first_sample, &recorded) != LiveMicLedger::Verdict::kNoTake) {
    live = recorded;
  }
  std::vector<int32_t> mono(static_cast<size_t>(b.frames()));
  constexpr size_t kChunk = kListenRate / 20;  // 50 ms
  for (size_t c = 0; c < channels; ++c) {
    for (size_t i = 0; i < mono.size(); ++i) mono[i] = values[i * static_cast<size_t>(b.channels) + c];
    Resampler& r = *t.listen[c];
    const std::vector<int16_t> out = r.Process(mono.data(), mono.size());
    // Output sample k stands for input time origin + k * rate / 16 kHz (soxr keeps the phase).
    const int64_t first_out = r.out_total;
    r.out_total += static_cast<int64_t>(out.size());
    for (size_t at = 0; at < out.size(); at += kChunk) {
      AudioChunk a;
      a.actor = d.actor;
      a.mic = d.channel_names[c];
      a.live = a.mic == live;
      a.pcm.assign(out.begin() + static_cast<std::ptrdiff_t>(at),
                   out.begin() + static_cast<std::ptrdiff_t>(std::min(out.size(), at + kChunk)));
      const double device_sample = static_cast<double>(t.listen_origin) +
                                   static_cast<double>(first_out + static_cast<int64_t>(at)) * rate / kListenRate;
      a.capture_ns = fit ? static_cast<MonoNs>(fit->Map(device_sample)) : b.timestamp_ns;
      a.house_position = house_->FrameAt(a.capture_ns);
      audio_.Publish(a);
    }
  }
}

void LiveMonitor::RunPictures() {
  // Each face stream is read as often as its fastest preview needs, mocap as often as its
  // updates go out; 10 ms keeps both close to their capture.
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    clock_->WaitUntil(lock, cv_, clock_->Now() + 10 * kNsPerMs);
    if (stopping_) break;
    lock.unlock();
    for (auto& [actor, taps] : face_taps_) {
      FanOut<FaceItem>& hub = *face_.at(actor);
      const bool watched = hub.subscribers() > 0;
      for (FrameTap& t : taps) {
        if (watched) {
          PollFace(t, hub);
        } else {
          t.started = false;  // nobody watches: start at the newest frame next time
        }
      }
    }
    if (mocap_tap_) {
      if (mocap_.subscribers() > 0) {
        PollMocap(*mocap_tap_);
      } else {
        mocap_tap_->started = false;
        mocap_tap_->recent.clear();
      }
    }
    lock.lock();
  }
}

std::vector<std::shared_ptr<const IndexedFrame>> LiveMonitor::Fresh(FrameTap& t) {
  uint64_t missed = 0;
  if (!t.started) {
    t.cursor = t.stream->frames().oldest_seq();
    (void)t.stream->frames().ReadFrom(&t.cursor, &missed);
    t.started = true;
    t.next_due_ns = 0;
    return {};
  }
  return t.stream->frames().ReadFrom(&t.cursor, &missed);
}

void LiveMonitor::Place(const FrameTap& t, const IndexedFrame& f, const std::optional<LinearMap>& fit, MonoNs* capture,
                        int64_t* stream_frame, std::optional<int64_t>* house_frame) const {
  const StreamDescriptor& d = t.stream->descriptor();
  *capture = fit ? static_cast<MonoNs>(fit->Map(static_cast<double>(f.index))) : f.frame->timestamp_ns;
  *stream_frame = f.index;
  house_frame->reset();
  if (auto pos = house_->FrameAt(*capture)) {
    // As a take places it (PlaceFrame: a jammed phone by its own timecode), in the slot nearest
    // that house position on the stream's own grid.
    const double placed = PlaceFrame(d, *f.frame, *pos, house_->rate()).position;
    const SlotGrid grid(d.rate, house_->rate());
    *stream_frame = grid.SlotAt(placed);
    *house_frame = grid.HouseFrameOf(*stream_frame);
  }
}

void LiveMonitor::PollFace(FrameTap& t, FanOut<FaceItem>& hub) {
  const auto fresh = Fresh(t);
  if (fresh.empty()) return;
  const StreamDescriptor& d = t.stream->descriptor();
  const auto fit = t.stream->fit();
  const double fps = std::min(options_.max_preview_fps, d.rate.value());
  const auto period = static_cast<MonoNs>(1e9 / std::max(0.1, fps));
  const auto half_frame = static_cast<MonoNs>(0.5e9 / std::max(0.1, d.rate.value()));
  for (const auto& f : fresh) {
    MonoNs capture = 0;
    int64_t stream_frame = 0;
    std::optional<int64_t> house_frame;
    Place(t, *f, fit, &capture, &stream_frame, &house_frame);
    if (capture + half_frame < t.next_due_ns) continue;  // more often than any preview is sent
    t.next_due_ns = std::max(t.next_due_ns, capture - half_frame) + period;
    auto u = std::make_shared<FaceUpdate>();
    u->actor = d.actor;
    u->capture_ns = capture;
    u->stream_frame = stream_frame;
    u->house_frame = house_frame;
    absl::Status s;
    if (d.kind == StreamKind::kFace) {
      const auto* face = dynamic_cast<const FaceFrame*>(f->frame.get());
      if (face == nullptr) continue;
      u->kind = FaceUpdate::Kind::kWeights;
      u->weights = face->weights;
    } else {
      const auto* image = dynamic_cast<const ImageFrame*>(f->frame.get());
      if (image == nullptr) continue;
      if (d.kind == StreamKind::kColor) {
        u->kind = FaceUpdate::Kind::kColor;
        s = encoder_.Color(d.format, image->data, &u->image);
      } else {
        u->kind = FaceUpdate::Kind::kDepth;
        s = encoder_.Depth(image->data, d.width, d.height, &u->image);
      }
    }
    if (!s.ok()) {
      // Said once per stream and watch; the recorder still writes the frame as it came.
      if (t.warned) continue;
      t.warned = true;
      spdlog::warn("monitor: no preview of {}: {}", d.name, std::string(s.message()));
      continue;
    }
    hub.Publish(std::move(u));
  }
}

namespace {

// The direction the object's local +Y axis points on the ground, as a turn about +Z from +Y
// (degrees), for Euler XYZ angles with R = Rz Ry Rx.
double HeadingDeg(const double r[3]) {
  const double sx = std::sin(r[0]), cx = std::cos(r[0]), sy = std::sin(r[1]);
  const double sz = std::sin(r[2]), cz = std::cos(r[2]);
  const double fx = cz * sy * sx - sz * cx, fy = sz * sy * sx + cz * cx;
  return std::atan2(-fx, fy) * 180 / std::numbers::pi;
}

}  // namespace

void LiveMonitor::PollMocap(FrameTap& t) {
  const auto fresh = Fresh(t);
  if (fresh.empty()) return;
  const StreamDescriptor& d = t.stream->descriptor();
  const auto fit = t.stream->fit();
  const auto period = static_cast<MonoNs>(1e9 / std::max(0.1, std::min(options_.max_mocap_hz, d.rate.value())));
  const auto half_frame = static_cast<MonoNs>(0.5e9 / std::max(0.1, d.rate.value()));
  for (const auto& f : fresh) {
    const auto* frame = dynamic_cast<const MocapObjectsFrame*>(f->frame.get());
    if (frame == nullptr) continue;
    MonoNs capture = 0;
    int64_t stream_frame = 0;
    std::optional<int64_t> house_frame;
    Place(t, *f, fit, &capture, &stream_frame, &house_frame);
    t.recent.push_back(capture);
    while (!t.recent.empty() && t.recent.front() < capture - kNsPerSecond) t.recent.pop_front();
    if (capture + half_frame < t.next_due_ns) continue;
    t.next_due_ns = std::max(t.next_due_ns, capture - half_frame) + period;
    MocapUpdate u;
    u.capture_ns = capture;
    u.stream_frame = stream_frame;
    u.house_frame = house_frame;
    u.nominal_hz = d.rate.value();
    if (t.recent.size() >= 2 && t.recent.back() > t.recent.front()) {
      u.achieved_hz = static_cast<double>(t.recent.size() - 1) * 1e9 / static_cast<double>(t.recent.back() - t.recent.front());
    }
    for (const std::string& actor : actors_) {
      ActorRoot r;
      r.actor = actor;
      const std::string prefix = actor + "_";
      for (const MocapObject& o : frame->objects) {
        if (o.name.compare(0, prefix.size(), prefix) != 0) continue;
        ++r.segments_visible;
        if (o.name.compare(prefix.size(), std::string::npos, "Hips") == 0) {
          r.tracked = true;
          for (int k = 0; k < 3; ++k) r.position_mm[k] = o.translation_mm[k];
          r.heading_deg = HeadingDeg(o.rotation_rad);
        }
      }
      int& expected = segments_expected_[actor];
      expected = std::max(expected, r.segments_visible);
      r.segments_expected = expected;
      u.actors.push_back(std::move(r));
    }
    u.objects = frame->objects;
    mocap_.Publish(u);
  }
}

}  // namespace duet
