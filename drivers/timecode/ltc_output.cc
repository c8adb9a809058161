// LTC output: libltc's encoder into an ALSA playback PCM, each frame placed by LtcOutputPlanner
// on the house clock. The thread writes one frame at a time (the PCM's buffer paces it) and
// reads the PCM's delay after each write, which is how the planner knows when a sample plays.

#include <algorithm>
#include <mutex>

#include "duet/base/clock.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/timecode_devices.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

class LtcOutputImpl final : public LtcOutputDevice {
 public:
  explicit LtcOutputImpl(LtcOutputConfig config) : config_(std::move(config)) {
    if (config_.channels <= config_.channel) config_.channels = config_.channel + 1;
  }
  ~LtcOutputImpl() override { Stop(); }
  const std::string& id() const override { return config_.id; }

  absl::Status Start(const HouseTime* house) override {
    auto pcm = PcmPlayback::Open(config_.pcm, config_.channels, config_.rate);
    if (!pcm.ok()) return pcm.status();
    thread_.Start([this, house, p = std::move(*pcm)]() mutable { Loop(house, std::move(p)); });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }
  LtcOutputStats stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }

 private:
  void Loop(const HouseTime* house, std::unique_ptr<PcmPlayback> pcm) {
    ReopenBackoff backoff;
    while (!thread_.stopping()) {
      if (pcm == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        auto p = PcmPlayback::Open(config_.pcm, config_.channels, config_.rate);
        if (!p.ok()) continue;
        spdlog::info("{}: {} open again", config_.id, config_.pcm);
        pcm = std::move(*p);
        backoff.Reset();
      }
      absl::Status s = Play(house, pcm.get());
      if (thread_.stopping()) break;
      spdlog::warn("{}: {}; re-opening", config_.id, std::string(s.message()));
      pcm.reset();
    }
  }

  // Plays until the PCM fails or the thread stops.
  absl::Status Play(const HouseTime* house, PcmPlayback* pcm) {
    LtcOutputPlanner planner(config_.rate, config_.house);
    LtcEncoder encoder(config_.rate, config_.house, config_.volume_dbfs);
    const auto mono_of = [house](double f) { return house->MonoOfFrame(f); };
    const auto frame_at = [house](double t) { return house->FrameAt(static_cast<MonoNs>(t)); };
    const int64_t silence_block = config_.rate / 100;
    int64_t written = 0;          // samples handed to the PCM
    std::vector<float> frame;     // the last encoded frame, not yet written
    int64_t expect = -1;          // the label the encoder holds next; -1: none (jam first)
    while (!thread_.stopping()) {
      const int64_t pending = static_cast<int64_t>(frame.size());
      const std::optional<LtcOutputPlan> plan = planner.Next(written + pending, mono_of, frame_at);
      if (!plan) {
        // No house fit or no playback readings yet: silence, and a reading.
        DUET_RETURN_IF_ERROR(Write(pcm, frame, &written));
        frame.assign(static_cast<size_t>(silence_block), 0.0f);
        DUET_RETURN_IF_ERROR(Write(pcm, frame, &written));
        DUET_RETURN_IF_ERROR(Observe(pcm, &planner, written));
        frame.clear();
        expect = -1;
        continue;
      }
      if (plan->rejam || expect < 0) {
        // Start (again) on the boundary: what is pending, then silence up to it.
        DUET_RETURN_IF_ERROR(Write(pcm, frame, &written));
        frame.assign(static_cast<size_t>(plan->hold), 0.0f);
      } else if (plan->hold > 0) {
        frame.insert(frame.end(), static_cast<size_t>(plan->hold), frame.empty() ? 0.0f : frame.back());
      } else if (plan->hold < 0) {
        frame.resize(frame.size() - std::min(frame.size(), static_cast<size_t>(-plan->hold)));
      }
      DUET_RETURN_IF_ERROR(Write(pcm, frame, &written));
      DUET_RETURN_IF_ERROR(Observe(pcm, &planner, written));
      frame.clear();
      if (expect != plan->frame) DUET_RETURN_IF_ERROR(encoder.SetFrame(plan->frame));
      encoder.EncodeFrame(&frame);
      expect = (plan->frame + 1) % config_.house.frames_per_day();
      std::lock_guard<std::mutex> lock(mu_);
      stats_ = planner.stats();
    }
    return absl::OkStatus();
  }

  // Writes mono samples on the configured channel.
  absl::Status Write(PcmPlayback* pcm, const std::vector<float>& mono, int64_t* written) {
    if (mono.empty()) return absl::OkStatus();
    interleaved_.assign(mono.size() * static_cast<size_t>(config_.channels), 0.0f);
    for (size_t i = 0; i < mono.size(); ++i) {
      interleaved_[i * static_cast<size_t>(config_.channels) + static_cast<size_t>(config_.channel)] = mono[i];
    }
    DUET_RETURN_IF_ERROR(pcm->Write(interleaved_.data(), static_cast<int64_t>(mono.size())));
    *written += static_cast<int64_t>(mono.size());
    return absl::OkStatus();
  }

  absl::Status Observe(PcmPlayback* pcm, LtcOutputPlanner* planner, int64_t written) {
    DUET_ASSIGN_OR_RETURN(int64_t delay, pcm->Delay());
    planner->ObservePlayback(written, delay, SystemClock::Get()->Now());
    return absl::OkStatus();
  }

  LtcOutputConfig config_;
  DeviceThread thread_;
  std::vector<float> interleaved_;
  mutable std::mutex mu_;
  LtcOutputStats stats_;
};

}  // namespace

std::unique_ptr<LtcOutputDevice> MakeLtcOutputDevice(LtcOutputConfig config) {
  return std::make_unique<LtcOutputImpl>(std::move(config));
}

}  // namespace duet
