#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "duet/drivers/alsa_cards.h"
#include "duet/drivers/frame_pool.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/alsa_mics.h"
#include "duet/drivers/timecode_parsers.h"
#include "spdlog/spdlog.h"

namespace duet {

absl::StatusOr<PcmConfig> ResolveMicsPcm(const AlsaMicsConfig& config) {
  if (config.rig_device.empty()) return config.pcm;
  auto name = PcmOfUsbDevice(ListSoundCards(config.sysfs_root), config.rig_device);
  if (!name.ok()) return absl::Status(name.status().code(), absl::StrCat(config.actor, "/mics: ", name.status().message()));
  PcmConfig pcm = config.pcm;
  pcm.pcm = *name;
  return pcm;
}

namespace {

// Opens the microphones' PCM, found afresh for a rig's card.
absl::StatusOr<std::unique_ptr<PcmCapture>> OpenMics(const AlsaMicsConfig& config) {
  if (config.pcm.replay != nullptr) return PcmCapture::Open(config.pcm);  // the logged card's reads
  auto pcm = ResolveMicsPcm(config);
  if (!pcm.ok()) return pcm.status();
  return PcmCapture::Open(*pcm);
}

// The PCM opened with at least both microphones' channels (and the LTC's).
AlsaMicsConfig WithChannels(AlsaMicsConfig c) {
  c.pcm.channels = std::max({c.pcm.channels, c.main_channel + 1, c.backup_channel + 1, c.ltc_channel + 1});
  return c;
}

// LTC on a spare input of the microphones' PCM, decoded on the capture thread: a line from house
// frames to this PCM's samples, fitted like the house LTC's (LtcFrameLine), so frames and
// microphone samples share one sample clock. Thread-compatible.
class MicsTimecode {
 public:
  MicsTimecode(std::string id, int rate, FrameRate house, int channel)
      : id_(std::move(id)), decoder_(rate, house.fps(), channel), line_(rate, house) {}

  // A new PCM: its counter starts again, so the line is learnt afresh.
  void Reset() {
    decoder_.Reset();
    line_.Reset();
    last_frame_.reset();
  }

  // Decodes one period whose first frame is sample `first` of the PCM; returns the line on the
  // PCM's counter (the core shifts it with the periods when it carries them across a re-open),
  // or nullopt before it is fitted.
  std::optional<AudioTimecodeLine> Feed(const PcmPeriod& p, int64_t first) {
    const LtcChannelDecoder::Period heard = decoder_.Feed(p.Int32Samples().data(), p.frames(), p.channels, first);
    for (const LtcReading& r : heard.readings) {
      if (const std::optional<int64_t> f = line_.Add(r)) last_frame_ = *f;
    }
    // The signal paused: the line is kept (the same sample clock), the first frame after it is
    // dropped again.
    if (heard.lost) {
      spdlog::warn("{}: LTC on input {} lost: its fitted line carries on (the same sample clock)", id_,
                   decoder_.channel());
      line_.Resume();
    }
    const bool locked = line_.valid() && last_frame_.has_value();
    if (locked && !locked_) {
      spdlog::info("{}: LTC on input {} locked: takes are cut on this PCM's sample clock", id_, decoder_.channel());
    }
    locked_ = locked;
    if (!locked) return std::nullopt;
    const std::optional<double> at = line_.SampleOf(*last_frame_);
    const std::optional<double> later = line_.SampleOf(*last_frame_ + kSpan);
    if (!at || !later) return std::nullopt;
    AudioTimecodeLine l;
    l.frame = *last_frame_;
    l.sample = *at;
    l.samples_per_frame = (*later - *at) / kSpan;
    return l;
  }

  LtcLineStats stats() const { return line_.stats(); }

 private:
  static constexpr int64_t kSpan = 1000;  // frames: the slope read over a long stretch of the line
  const std::string id_;
  LtcChannelDecoder decoder_;
  LtcFrameLine line_;
  std::optional<int64_t> last_frame_;
  bool locked_ = false;  // the line was valid after the last period
};

class AlsaMicsImpl final : public AlsaMicsDevice {
 public:
  explicit AlsaMicsImpl(AlsaMicsConfig config) : config_(WithChannels(std::move(config))) {
    info_.id = config_.actor + "/mics";
    info_.kind = "mics";
    info_.backend = "alsa";
    StreamDescriptor audio;
    audio.name = config_.actor + "/audio";
    audio.kind = StreamKind::kAudio;
    audio.actor = config_.actor;
    audio.device_id = info_.id;
    audio.rate = Rational{config_.pcm.rate, 1};
    audio.sample_format = config_.pcm.format;
    audio.format = SampleFormatStreamName(audio.sample_format);
    audio.channel_names = {"main", "backup"};
    info_.streams = {audio};
    if (config_.ltc_channel >= 0) timecode_.emplace(info_.id, config_.pcm.rate, config_.house, config_.ltc_channel);
  }
  ~AlsaMicsImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    auto out = outputs.For(info_.streams[0].name);
    if (!out.ok()) return out.status();
    auto pcm = OpenMics(config_);
    if (!pcm.ok()) return pcm.status();
    if (!config_.rig_device.empty()) spdlog::info("{}: the rig's sound card is {}", info_.id, (*pcm)->config().pcm);
    thread_.Start([this, out = *out, p = std::move(*pcm)]() mutable { Loop(out, std::move(p)); },
                  config_.pcm.replay != nullptr ? config_.pcm.clock : nullptr);
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }
  void StallOnceForTest(int ms) override { stall_ms_ = ms; }
  PcmStats pcm_stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }

 private:
  void Loop(StreamOutput* out, std::unique_ptr<PcmCapture> pcm) {
    ReopenBackoff backoff;
    while (!thread_.stopping()) {
      if (pcm == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        auto p = OpenMics(config_);
        if (!p.ok()) continue;
        pcm = std::move(*p);
        backoff.Reset();
        reanchor_ = true;
        if (timecode_) timecode_->Reset();
        out->ReportFault(absl::StrCat(config_.pcm.pcm, " open again"), false);
      }
      if (const int ms = stall_ms_.exchange(0); ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(ms));
      auto period = pcm->Read(500);
      if (!period.ok()) {
        if (period.status().code() == absl::StatusCode::kDeadlineExceeded) continue;
        out->ReportFault(std::string(period.status().message()), true);
        pcm.reset();
        continue;
      }
      const int64_t n = period->frames();
      std::shared_ptr<CapturedAudio> block = pool_.Acquire();
      // The PCM's own count; a new PCM counts from 0, an overrun's lost samples are not in it:
      // the core places both on the stream's count by time.
      block->first_sample = period->first_sample;
      block->counter_restarted = reanchor_;
      block->overrun = period->xrun_before;
      reanchor_ = false;
      block->timestamp_ns = period->timestamp_ns;
      // The main and backup channels' bytes as the PCM gave them.
      block->channels = 2;
      block->format = config_.pcm.format;
      const size_t bps = BytesPerSample(block->format);
      block->data.resize(static_cast<size_t>(n) * 2 * bps);
      for (int64_t i = 0; i < n; ++i) {
        const uint8_t* frame = period->raw.data() + static_cast<size_t>(i * period->channels) * bps;
        uint8_t* to = block->data.data() + static_cast<size_t>(2 * i) * bps;
        std::memcpy(to, frame + static_cast<size_t>(config_.main_channel) * bps, bps);
        std::memcpy(to + bps, frame + static_cast<size_t>(config_.backup_channel) * bps, bps);
      }
      block->timecode_line.reset();  // a recycled block keeps its last line otherwise
      if (timecode_) {
        // The count runs on past an overrun's lost samples: the line after it is learnt afresh
        // on the count as it now runs.
        if (period->xrun_before) timecode_->Reset();
        block->timecode_line = timecode_->Feed(*period, period->first_sample);
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        stats_ = pcm->stats();
      }
      out->PushAudio(std::move(block));
    }
  }

  const AlsaMicsConfig config_;
  DeviceInfo info_;
  FramePool<CapturedAudio> pool_;  // periods recycled once the core lets go of them
  std::atomic<int> stall_ms_{0};
  bool reanchor_ = false;
  std::optional<MicsTimecode> timecode_;  // capture thread only
  DeviceThread thread_;
  mutable std::mutex mu_;
  PcmStats stats_;
};

}  // namespace

std::unique_ptr<AlsaMicsDevice> MakeAlsaMicsDevice(AlsaMicsConfig config) {
  return std::make_unique<AlsaMicsImpl>(std::move(config));
}

}  // namespace duet
