#include <algorithm>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/timecode_devices.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// The PCM opened with at least the LTC channel.
PcmConfig WithChannel(PcmConfig c, int channel) {
  c.channels = std::max(c.channels, channel + 1);
  return c;
}

class LtcDeviceImpl final : public LtcTimecodeDevice {
 public:
  LtcDeviceImpl(std::string id, PcmConfig pcm, int channel, FrameRate house)
      : pcm_(WithChannel(std::move(pcm), channel)), house_(house), decoder_(pcm_.rate, house.fps(), channel),
        line_(pcm_.rate, house) {
    info_.id = std::move(id);
    info_.kind = "timecode";
    // Frame times are their period's timestamp plus the offset into it: read times (or
    // htimestamps latched with the hardware pointer), never early, late by a varying latency.
    info_.timestamps = TimestampKind::kArrival;
    info_.backend = "ltc";
  }
  ~LtcDeviceImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(TimecodeOutput* out) override {
    // Open once here so a wrong PCM name is an error at start, not a log line.
    auto pcm = PcmCapture::Open(pcm_);
    if (!pcm.ok()) return pcm.status();
    thread_.Start([this, out, p = std::move(*pcm)]() mutable { Loop(out, std::move(p)); },
                  pcm_.replay != nullptr ? pcm_.clock : nullptr);
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }
  std::optional<double> SignalLevelDbfs() const override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!stats_.signal) return std::nullopt;
    return stats_.volume_dbfs;
  }
  LtcInputStats stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    LtcInputStats s = stats_;
    s.line = line_.stats();
    return s;
  }

 private:
  void Loop(TimecodeOutput* out, std::unique_ptr<PcmCapture> pcm) {
    ReopenBackoff backoff;
    while (!thread_.stopping()) {
      if (pcm == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        auto p = PcmCapture::Open(pcm_);
        if (!p.ok()) continue;
        spdlog::info("{}: {} open again", info_.id, pcm_.pcm);
        pcm = std::move(*p);
        backoff.Reset();
        Relearn();  // a new PCM: its read times say nothing of the old one's
        std::lock_guard<std::mutex> lock(mu_);
        sample_base_ = next_sample_;  // the new PCM counts from 0
      }
      auto period = pcm->Read(200);
      if (!period.ok()) {
        if (period.status().code() == absl::StatusCode::kDeadlineExceeded) {
          LoseSignal();
          continue;
        }
        spdlog::warn("{}: {}", info_.id, std::string(period.status().message()));
        LoseSignal();
        pcm.reset();
        continue;
      }
      // Samples were lost and the count runs on without them: as after a re-open.
      if (period->xrun_before) Relearn();
      Process(*period, out);
      std::lock_guard<std::mutex> lock(mu_);
      stats_.xruns = pcm->stats().xruns;
    }
  }

  // The count broke (a re-open, an overrun): the decoder, the line and the period times are
  // learnt afresh on the count as it now runs.
  void Relearn() {
    decoder_.Reset();
    std::lock_guard<std::mutex> lock(mu_);
    line_.Reset();
    periods_.Reset();
  }

  void LoseSignal() {
    std::lock_guard<std::mutex> lock(mu_);
    LoseSignalLocked();
  }
  // No LTC: the generator usually comes back on the same timeline (a pulled cable), so the
  // line is kept; a real jump is found by the line's own gate.
  void LoseSignalLocked() {
    if (stats_.signal) {
      spdlog::warn("{}: LTC lost", info_.id);
      line_.Resume();
    }
    stats_.signal = false;
  }

  void Process(const PcmPeriod& p, TimecodeOutput* out) {
    const int64_t first = sample_base_ + p.first_sample;
    const LtcChannelDecoder::Period heard = decoder_.Feed(p.Int32Samples().data(), p.frames(), p.channels, first);
    periods_.Add(first, p.timestamp_ns);
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.periods;
    next_sample_ = first + p.frames();
    if (heard.lost) LoseSignalLocked();  // no frame for ten frames' worth of samples
    for (const LtcReading& r : heard.readings) {
      if (!stats_.signal) spdlog::info("{}: LTC {} at {:.1f} dBFS", info_.id, r.fields.ToString(), r.volume_dbfs);
      stats_.signal = true;
      stats_.volume_dbfs = r.volume_dbfs;
      stats_.user_bits = r.user_bits;
      if (r.date) stats_.date = absl::StrFormat("%04d-%02d-%02d%s", r.date->year, r.date->month, r.date->day, r.date->timezone);
      const std::optional<int64_t> frame = line_.Add(r);
      if (!frame) continue;
      // The frame's first bit, on the fitted line once it has a few frames (the reading itself
      // before that), timed from period timestamps like every audio stream, so the house clock's
      // points carry the same kind of timing error as the microphones' and the core fits both
      // alike: by the earliest of the last few periods' (RecentPeriodTimes says why; some
      // plugins' htimestamps, the ALSA jack plugin's among them, are read times as well).
      const std::optional<double> fitted = line_.valid() ? line_.SampleOf(*frame) : std::nullopt;
      const double at = fitted ? *fitted : r.Position();
      out->PushTimecode(*frame, *periods_.TimeOf(at));  // Add() above: never empty here
    }
  }

  DeviceInfo info_;
  const PcmConfig pcm_;
  const FrameRate house_;
  DeviceThread thread_;
  LtcChannelDecoder decoder_;             // capture thread only
  RecentPeriodTimes periods_{pcm_.rate};  // capture thread only
  mutable std::mutex mu_;
  LtcFrameLine line_;
  int64_t sample_base_ = 0, next_sample_ = 0;
  LtcInputStats stats_;
};

}  // namespace

std::unique_ptr<LtcTimecodeDevice> MakeLtcTimecodeDevice(std::string id, PcmConfig pcm, int channel,
                                                         FrameRate house) {
  return std::make_unique<LtcDeviceImpl>(std::move(id), std::move(pcm), channel, house);
}

}  // namespace duet
