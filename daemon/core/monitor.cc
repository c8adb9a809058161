#include "daemon/core/monitor.h"

#include <cmath>

namespace duet {

LiveMonitor::LiveMonitor(std::vector<CaptureStream*> audio_streams, const HouseClock* house, const Clock* clock,
                         MonitorOptions options)
    : house_(house),
      clock_(clock),
      options_(options),
      meters_(clock, options.slow_limit_ns),
      timecode_(clock, options.slow_limit_ns) {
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
    if (meters_.subscribers() > 0) {
      PollMeters();
    } else if (meters_running_) {
      // Nobody watches: forget the taps' state, start afresh at the newest data next time.
      for (AudioTap& t : taps_) t.meters.reset();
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

void LiveMonitor::PollMeters() {
  meters_running_ = true;
  for (AudioTap& t : taps_) {
    const StreamDescriptor& d = t.stream->descriptor();
    if (t.meters == nullptr) {
      const int rate = static_cast<int>(d.rate.num / d.rate.den);
      t.meters = std::make_unique<MeterAccumulator>(rate, d.channel_names);
      // From what arrives next: a watcher wants the level now, not the pre-roll's.
      uint64_t skipped = 0;
      t.cursor = t.stream->audio().oldest_seq();
      (void)t.stream->audio().ReadFrom(&t.cursor, &skipped);
      continue;
    }
    uint64_t missed = 0;
    const auto blocks = t.stream->audio().ReadFrom(&t.cursor, &missed);
    const auto fit = t.stream->fit();
    for (const auto& b : blocks) {
      for (const MeterWindow& w : t.meters->Feed(b->samples.data(), b->channels, b->frames(), b->first_sample)) {
        MeterUpdate u;
        u.actor = d.actor;
        u.samples = w.samples;
        u.mics = w.mics;
        u.capture_ns = fit ? static_cast<MonoNs>(fit->Map(static_cast<double>(w.first_sample))) : b->timestamp_ns;
        if (auto f = house_->FrameAt(u.capture_ns)) u.house_frame = static_cast<int64_t>(std::floor(*f));
        meters_.Publish(u);
      }
    }
  }
}

}  // namespace duet
