#include "sim/sim_pcm.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "sim/lies.h"

namespace duet::sim {
namespace {

constexpr int kChannels = 2;  // main, backup

int32_t ToPcm(double v) {
  v = std::clamp(v, -1.0, 1.0 - 1.0 / 8388608.0);
  return static_cast<int32_t>(std::lround(v * 8388608.0)) * 256;  // 24-bit in full-scale int32
}

// A hardware pointer's timestamp is latched after the samples it counts, never before them.
Hostility LateOnly(Hostility h) {
  h.two_sided = false;
  h.early_rate = 0;
  return h;
}

class SimPcm final : public PcmSource {
 public:
  SimPcm(std::shared_ptr<const SimWorld> world, const RigLies& lies, int actor_index, const PcmConfig& config, int opens)
      : world_(std::move(world)), lies_(lies), actor_index_(actor_index), period_(config.period_frames),
        name_(absl::StrCat("sim:", actor_index)),
        ns_per_sample_(1e9 / (config.rate * (1 + lies.audio_drift_ppm * 1e-6))),
        jitter_(world_->config().seed * 41 + static_cast<uint32_t>(actor_index) + 7919u * static_cast<uint32_t>(opens), 0.0,
                lies.audio_jitter_ms, LateOnly(world_->config().hostility)),
        noise_rng_(world_->config().seed * 43 + static_cast<uint32_t>(actor_index) + 104729u * static_cast<uint32_t>(opens)) {
    // The interface's sample clock has its own phase against house frames.
    const Hostility& h = world_->config().hostility;
    std::mt19937_64 phase_rng(world_->config().seed * 47 + static_cast<uint32_t>(actor_index) + 31u * static_cast<uint32_t>(opens));
    const double phase_ns = h.random_counters
                                ? std::uniform_real_distribution<double>(0, period_ * ns_per_sample_)(phase_rng)
                                : 3.7e6;
    epoch_ns_ = static_cast<double>(world_->clock()->Now()) + phase_ns;
    world_->PublishAudioClock(actor_index_, {epoch_ns_, ns_per_sample_, 0});
    other_pitch_ = actor_index_ == 0 ? lies_.voice_pitch_hz * 1.5 : lies_.voice_pitch_hz / 1.5;
  }

  const std::string& name() const override { return name_; }
  int channels() const override { return kChannels; }
  int period_frames() const override { return period_; }

  absl::StatusOr<PcmRead> Read(int timeout_ms) override {
    const Clock& clock = *world_->clock();
    const MonoNs deadline = clock.Now() + int64_t{timeout_ms} * kNsPerMs;
    // The next period the interface delivers; a dropout's periods are lost on the bus and the
    // buffer overruns meanwhile.
    while (!pending_) {
      const double t_first = epoch_ns_ + static_cast<double>(next_) * ns_per_sample_;
      if (world_->DroppedOut(actor_index_, t_first)) {
        next_ += period_;
        lost_ = true;
        continue;
      }
      const double t_end = t_first + period_ * ns_per_sample_;
      pending_ = static_cast<MonoNs>(t_end) + jitter_.Next();
    }
    const MonoNs ready = std::max(*pending_, static_cast<MonoNs>(epoch_ns_ + static_cast<double>(next_ + period_) * ns_per_sample_));
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(clock, lock, cv_, std::min(ready, deadline), [] { return false; });
    }
    if (clock.Now() < ready) return absl::DeadlineExceededError(absl::StrCat(name_, ": no audio for ", timeout_ms, " ms"));
    if (lost_) ++xruns_;
    lost_ = false;
    Synthesize(next_);
    PcmRead r;
    r.raw = raw_;
    r.frames = period_;
    r.have_ts = true;
    r.ts_ns = *pending_;  // the hardware pointer at the period's end, nothing more waiting
    r.avail_after = 0;
    r.arrival_ns = clock.Now();
    r.xruns = xruns_;
    pending_.reset();
    next_ += period_;
    return r;
  }

 private:
  // Period [first, first + period) of the device's samples: each actor's voice on its own main
  // microphone, the partner's leaking in, the slate claps on the sample nearest their true
  // time, a dead main's noise floor.
  void Synthesize(int64_t first) {
    const double t_first = epoch_ns_ + static_cast<double>(first) * ns_per_sample_;
    const double t_end = t_first + period_ * ns_per_sample_;
    raw_.resize(static_cast<size_t>(period_) * kChannels * BytesPerSample(kSimAudioFormat));
    clap_.assign(static_cast<size_t>(period_), 0.0);
    // Claps land on the sample nearest their true time, at full amplitude, then decay.
    for (double tc : world_->ClapsBetween(t_first - 30e6, t_end)) {
      const int64_t ic = std::llround((tc - epoch_ns_) / ns_per_sample_);
      for (int64_t i = std::max<int64_t>(ic, first); i < first + period_ && i < ic + 1440; ++i) {
        const double decay = std::exp(-static_cast<double>(i - ic) / 240.0);
        // The onset is the loudest sample (louder than any speech under it), so a reader can
        // find the clap's sample by its peak.
        const double shape = i == ic ? 1.0 : 0.4 * std::sin(static_cast<double>(i - ic) * 1.7);
        clap_[static_cast<size_t>(i - first)] += 0.95 * decay * shape;
      }
    }
    // A dead main is judged per period (a cable is pulled once, not sample by sample).
    const bool main_dead = world_->MainMicDead(actor_index_, t_first);
    const int other = 1 - actor_index_;
    for (int i = 0; i < period_; ++i) {
      const double t = epoch_ns_ + static_cast<double>(first + i) * ns_per_sample_;
      double env_self = 0, env_other = 0;
      const double self = Voice(*world_, actor_index_, lies_.voice_pitch_hz, t, &env_self);
      const double partner = Voice(*world_, other, other_pitch_, t, &env_other);
      const double c = clap_[static_cast<size_t>(i)];
      const double main_noise = 0.002 * noise_(noise_rng_);
      const double main = main_dead ? main_noise / 100 : 0.20 * self + 0.02 * partner + c + main_noise;
      const double backup = 0.12 * self + 0.04 * partner + 0.8 * c + 0.003 * noise_(noise_rng_);
      const int32_t pair[kChannels] = {ToPcm(main), ToPcm(backup)};
      ConvertFromInt32(kSimAudioFormat, pair, kChannels,
                       raw_.data() + static_cast<size_t>(kChannels * i) * BytesPerSample(kSimAudioFormat));
    }
  }

  const std::shared_ptr<const SimWorld> world_;
  const RigLies lies_;
  const int actor_index_;
  const int period_;
  const std::string name_;
  const double ns_per_sample_;
  double epoch_ns_ = 0;   // true time of the device's sample 0
  double other_pitch_ = 0;
  Noise jitter_;
  std::mt19937 noise_rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  int64_t next_ = 0;      // the next period's first sample
  std::optional<MonoNs> pending_;  // its hardware timestamp, once decided
  bool lost_ = false;     // periods were lost since the last read
  int64_t xruns_ = 0;
  std::vector<uint8_t> raw_;
  std::vector<double> clap_;
  std::mutex mu_;
  std::condition_variable cv_;
};

}  // namespace

PcmSourceOpener SimPcmOpener(std::shared_ptr<const SimWorld> world, RigLies lies, int actor_index) {
  auto opens = std::make_shared<int>(0);
  return [world = std::move(world), lies, actor_index, opens](const PcmConfig& config) -> absl::StatusOr<std::unique_ptr<PcmSource>> {
    if (config.format != kSimAudioFormat) {
      return absl::InvalidArgumentError(absl::StrCat("sim:", actor_index, ": the simulated interface captures ",
                                                     SampleFormatName(kSimAudioFormat), " only"));
    }
    if (config.channels > kChannels) {
      return absl::InvalidArgumentError(absl::StrCat("sim:", actor_index, ": the simulated interface has ", kChannels, " channels"));
    }
    return std::unique_ptr<PcmSource>(std::make_unique<SimPcm>(world, lies, actor_index, config, (*opens)++));
  };
}

}  // namespace duet::sim
