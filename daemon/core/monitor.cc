#include "daemon/core/monitor.h"

#include <soxr.h>

#include <algorithm>
#include <cmath>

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

LiveMonitor::LiveMonitor(std::vector<CaptureStream*> audio_streams, const HouseClock* house, const Clock* clock,
                         MonitorOptions options)
    : house_(house),
      clock_(clock),
      options_(options),
      meters_(clock, options.slow_limit_ns),
      timecode_(clock, options.slow_limit_ns),
      audio_(clock, options.slow_limit_ns) {
  for (CaptureStream* s : audio_streams) {
    AudioTap t;
    t.stream = s;
    taps_.push_back(std::move(t));
  }
  thread_ = std::thread([this] { Run(); });
}

LiveMonitor::~LiveMonitor() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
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
      {
        for (const MeterWindow& w : t.meters->Feed(b->samples.data(), b->channels, b->frames(), b->first_sample)) {
          if (!meters) continue;
          MeterUpdate u;
          u.actor = d.actor;
          u.samples = w.samples;
          u.mics = w.mics;
          u.capture_ns = fit ? static_cast<MonoNs>(fit->Map(static_cast<double>(w.first_sample))) : b->timestamp_ns;
          if (auto f = house_->FrameAt(u.capture_ns)) u.house_frame = static_cast<int64_t>(std::floor(*f));
          meters_.Publish(u);
        }
      }
      if (listen) Listen(t, *b, fit);
    }
  }
}

void LiveMonitor::Listen(AudioTap& t, const CapturedAudio& b, const std::optional<LinearMap>& fit) {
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
  const std::string live = t.meters != nullptr ? t.meters->live() : "";
  std::vector<int32_t> mono(static_cast<size_t>(b.frames()));
  constexpr size_t kChunk = kListenRate / 20;  // 50 ms
  for (size_t c = 0; c < channels; ++c) {
    for (size_t i = 0; i < mono.size(); ++i) mono[i] = b.samples[i * static_cast<size_t>(b.channels) + c];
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

}  // namespace duet
