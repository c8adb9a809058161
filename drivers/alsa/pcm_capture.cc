#include <alsa/asoundlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <ctime>
#include <mutex>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/drivers/alsa_pcm.h"
#include "duet/devicelog/v1/devicelog.pb.h"

namespace duet {
namespace {

snd_pcm_format_t AlsaFormat(SampleFormat f) {
  switch (f) {
    case SampleFormat::kS16Le: return SND_PCM_FORMAT_S16_LE;
    case SampleFormat::kS24_3Le: return SND_PCM_FORMAT_S24_3LE;
    case SampleFormat::kS32Le: return SND_PCM_FORMAT_S32_LE;
    case SampleFormat::kFloatLe: return SND_PCM_FORMAT_FLOAT_LE;
  }
  return SND_PCM_FORMAT_UNKNOWN;
}

MonoNs ToNs(const snd_htimestamp_t& t) { return int64_t{t.tv_sec} * kNsPerSecond + t.tv_nsec; }

// CLOCK_MONOTONIC, the domain snd_pcm_htimestamp reports in.
MonoNs MonotonicNow() { return SystemClock::Get()->Now(); }

absl::Status AlsaError(int err, const std::string& what, const std::string& pcm) {
  const std::string msg = absl::StrCat(what, "(", pcm, "): ", snd_strerror(err));
  if (err == -ENOENT || err == -ENODEV || err == -EBUSY || err == -ENXIO) return absl::UnavailableError(msg);
  return absl::InvalidArgumentError(msg);
}

// What the PCM offers, for an error message that helps.
std::string Capabilities(snd_pcm_t* pcm) {
  snd_pcm_hw_params_t* hw = nullptr;
  snd_pcm_hw_params_alloca(&hw);
  if (snd_pcm_hw_params_any(pcm, hw) < 0) return "nothing";
  std::vector<std::string> formats;
  for (SampleFormat f : {SampleFormat::kS16Le, SampleFormat::kS24_3Le, SampleFormat::kS32Le, SampleFormat::kFloatLe}) {
    if (snd_pcm_hw_params_test_format(pcm, hw, AlsaFormat(f)) == 0) formats.push_back(SampleFormatName(f));
  }
  unsigned rmin = 0, rmax = 0, cmin = 0, cmax = 0;
  int dir = 0;
  snd_pcm_hw_params_get_rate_min(hw, &rmin, &dir);
  snd_pcm_hw_params_get_rate_max(hw, &rmax, &dir);
  snd_pcm_hw_params_get_channels_min(hw, &cmin);
  snd_pcm_hw_params_get_channels_max(hw, &cmax);
  return absl::StrCat("formats ", formats.empty() ? "none of S16_LE/S24_3LE/S32_LE/FLOAT_LE" : absl::StrJoin(formats, ","),
                      ", rates ", rmin, "-", rmax, ", channels ", cmin, "-", cmax);
}


// alsa-lib's capture PCM.
class AlsaPcm final : public PcmSource {
 public:
  // Opens and starts it; see PcmCapture::Open for the errors.
  static absl::StatusOr<std::unique_ptr<PcmSource>> Open(const PcmConfig& config);
  ~AlsaPcm() override { snd_pcm_close(pcm_); }
  const std::string& name() const override { return name_; }
  int channels() const override { return channels_; }
  int period_frames() const override { return period_; }
  absl::StatusOr<PcmRead> Read(int timeout_ms) override;

 private:
  AlsaPcm(snd_pcm_t* pcm, const PcmConfig& config, int channels, int period)
      : pcm_(pcm), name_(config.pcm), format_(config.format), channels_(channels), period_(period), timed_(config.log != nullptr) {}
  absl::Status Recover(int err);

  snd_pcm_t* const pcm_;
  const std::string name_;
  const SampleFormat format_;
  const int channels_;
  const int period_;
  const bool timed_;           // the read's arrival is wanted (a device log)
  int64_t xruns_ = 0;
  bool resumed_ = false;
  std::vector<uint8_t> raw_;
};

absl::StatusOr<std::unique_ptr<PcmSource>> AlsaPcm::Open(const PcmConfig& config) {
  snd_pcm_t* pcm = nullptr;
  int err = snd_pcm_open(&pcm, config.pcm.c_str(), SND_PCM_STREAM_CAPTURE, SND_PCM_NONBLOCK);
  if (err < 0) return AlsaError(err, "snd_pcm_open", config.pcm);
  struct Closer {
    snd_pcm_t* pcm;
    ~Closer() {
      if (pcm != nullptr) snd_pcm_close(pcm);
    }
  } closer{pcm};  // until the source owns it
  snd_pcm_hw_params_t* hw = nullptr;
  snd_pcm_hw_params_alloca(&hw);
  snd_pcm_hw_params_any(pcm, hw);
  auto refuse = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat(config.pcm, ": cannot ", what, "; it offers ", Capabilities(pcm)));
  };
  if (snd_pcm_hw_params_set_access(pcm, hw, SND_PCM_ACCESS_RW_INTERLEAVED) < 0) return refuse("read interleaved");
  if (snd_pcm_hw_params_set_format(pcm, hw, AlsaFormat(config.format)) < 0) {
    return refuse(absl::StrCat("capture ", SampleFormatName(config.format)));
  }
  unsigned channels = static_cast<unsigned>(config.channels);
  if (snd_pcm_hw_params_set_channels_near(pcm, hw, &channels) < 0 || channels < static_cast<unsigned>(config.channels)) {
    return refuse(absl::StrCat("capture ", config.channels, " channels"));
  }
  snd_pcm_hw_params_set_rate_resample(pcm, hw, 0);
  if (snd_pcm_hw_params_set_rate(pcm, hw, static_cast<unsigned>(config.rate), 0) < 0) {
    return refuse(absl::StrCat("capture at ", config.rate, " Hz without resampling"));
  }
  snd_pcm_uframes_t period = static_cast<snd_pcm_uframes_t>(config.period_frames);
  int dir = 0;
  snd_pcm_hw_params_set_period_size_near(pcm, hw, &period, &dir);
  snd_pcm_uframes_t buffer = period * static_cast<snd_pcm_uframes_t>(std::max(config.periods, 2));
  snd_pcm_hw_params_set_buffer_size_near(pcm, hw, &buffer);
  if ((err = snd_pcm_hw_params(pcm, hw)) < 0) return AlsaError(err, "snd_pcm_hw_params", config.pcm);

  snd_pcm_sw_params_t* sw = nullptr;
  snd_pcm_sw_params_alloca(&sw);
  snd_pcm_sw_params_current(pcm, sw);
  snd_pcm_sw_params_set_tstamp_mode(pcm, sw, SND_PCM_TSTAMP_ENABLE);
  snd_pcm_sw_params_set_tstamp_type(pcm, sw, SND_PCM_TSTAMP_TYPE_MONOTONIC);
  snd_pcm_sw_params_set_avail_min(pcm, sw, period);
  snd_pcm_sw_params_set_start_threshold(pcm, sw, 1);
  if ((err = snd_pcm_sw_params(pcm, sw)) < 0) return AlsaError(err, "snd_pcm_sw_params", config.pcm);
  if ((err = snd_pcm_prepare(pcm)) < 0) return AlsaError(err, "snd_pcm_prepare", config.pcm);
  if ((err = snd_pcm_start(pcm)) < 0) return AlsaError(err, "snd_pcm_start", config.pcm);
  closer.pcm = nullptr;
  return std::unique_ptr<PcmSource>(new AlsaPcm(pcm, config, static_cast<int>(channels), static_cast<int>(period)));
}

absl::Status AlsaPcm::Recover(int err) {
  if (err == -EPIPE) {
    ++xruns_;
  } else if (err == -ESTRPIPE) {
    while ((err = snd_pcm_resume(pcm_)) == -EAGAIN) {
      timespec t{0, 10'000'000};
      nanosleep(&t, nullptr);
    }
    resumed_ = true;
    if (err == 0) return absl::OkStatus();
  } else {
    return absl::UnavailableError(absl::StrCat(name_, ": ", snd_strerror(err)));
  }
  if ((err = snd_pcm_prepare(pcm_)) < 0) return absl::UnavailableError(absl::StrCat(name_, ": prepare: ", snd_strerror(err)));
  if ((err = snd_pcm_start(pcm_)) < 0 && err != -EBADFD) {
    return absl::UnavailableError(absl::StrCat(name_, ": start: ", snd_strerror(err)));
  }
  return absl::OkStatus();
}

absl::StatusOr<PcmRead> AlsaPcm::Read(int timeout_ms) {
  const snd_pcm_uframes_t period = static_cast<snd_pcm_uframes_t>(period_);
  const MonoNs deadline = MonotonicNow() + int64_t{timeout_ms} * kNsPerMs;
  for (;;) {
    for (;;) {
      const snd_pcm_sframes_t avail = snd_pcm_avail_update(pcm_);
      if (avail < 0) {
        if (absl::Status s = Recover(static_cast<int>(avail)); !s.ok()) return s;
        continue;
      }
      if (static_cast<snd_pcm_uframes_t>(avail) >= period) break;
      const MonoNs left = deadline - MonotonicNow();
      if (left <= 0) return absl::DeadlineExceededError(absl::StrCat(name_, ": no audio for ", timeout_ms, " ms"));
      const int w = snd_pcm_wait(pcm_, static_cast<int>(std::max<MonoNs>(1, left / kNsPerMs)));
      if (w < 0) {
        if (absl::Status s = Recover(w); !s.ok()) return s;
      }
    }
    raw_.resize(BytesPerSample(format_) * static_cast<size_t>(channels_) * period);
    const snd_pcm_sframes_t got = snd_pcm_readi(pcm_, raw_.data(), period);
    PcmRead r;
    r.arrival_ns = timed_ ? MonotonicNow() : 0;
    if (got < 0) {
      if (absl::Status s = Recover(static_cast<int>(got)); !s.ok()) return s;
      continue;
    }
    r.raw = std::span<const uint8_t>(raw_.data(), BytesPerSample(format_) * static_cast<size_t>(channels_) * static_cast<size_t>(got));
    r.frames = got;
    snd_pcm_uframes_t avail_after = 0;
    snd_htimestamp_t ts{};
    r.have_ts = snd_pcm_htimestamp(pcm_, &avail_after, &ts) == 0 && (ts.tv_sec != 0 || ts.tv_nsec != 0);
    if (r.have_ts) {
      r.ts_ns = ToNs(ts);
      r.avail_after = static_cast<int64_t>(avail_after);
    } else {
      // The time stands in for the hardware pointer's: what is still queued after this period is
      // newer than it, so count it too. The clock is read after the queue is counted: a period
      // that lands between the read and the count then makes the timestamp late, as every read
      // time is, never a period early (which a lower-envelope fit would latch onto).
      r.queued = std::max<snd_pcm_sframes_t>(0, snd_pcm_avail_update(pcm_));
      r.counted_ns = MonotonicNow();
    }
    r.xruns = xruns_;
    r.resumed = std::exchange(resumed_, false);
    return r;
  }
}

// A device log's reads (seam "pcm"), each handed back at its logged arrival on the replay's clock.
class LoggedPcm final : public PcmSource {
 public:
  // The PCM as the logged reads show it was opened: its name, channel count and period.
  explicit LoggedPcm(const PcmConfig& config)
      : clock_(*config.clock), name_(config.pcm), format_(config.format), channels_(config.channels),
        period_(config.period_frames), records_(config.replay->Read()) {
    for (auto probe = config.replay->Read(); const ReplayRecord* r = probe->Peek(); probe->Next()) {
      devicelog::v1::PcmRead read;
      if (r->seam != "pcm" || !ParseRecord(*r, &read)) continue;
      channels_ = static_cast<int>(read.channels());
      period_ = static_cast<int>(read.frames());
      name_ = read.pcm();
      break;
    }
  }
  const std::string& name() const override { return name_; }
  int channels() const override { return channels_; }
  int period_frames() const override { return period_; }
  absl::StatusOr<PcmRead> Read(int timeout_ms) override;

 private:
  const Clock& clock_;
  std::string name_;
  const SampleFormat format_;
  int channels_;
  int period_;
  std::unique_ptr<ReplayCursor> records_;  // at the next record to hand back
  std::string raw_;
  std::mutex mu_;  // for waiting on the replay clock
  std::condition_variable cv_;
};

absl::StatusOr<PcmRead> LoggedPcm::Read(int timeout_ms) {
  ReplayCursor& records = *records_;
  while (records.Peek() != nullptr && records.Peek()->seam != "pcm") records.Next();
  const MonoNs deadline = clock_.Now() + int64_t{timeout_ms} * kNsPerMs;
  const MonoNs arrival = records.Peek() != nullptr ? records.Peek()->arrival_ns : INT64_MAX;
  {
    // Nothing logged before the timeout is a PCM that gave nothing for that long; after the last
    // record the device stays silent.
    std::unique_lock<std::mutex> lock(mu_);
    WaitUntilOr(clock_, lock, cv_, std::min(arrival, deadline), [] { return false; });
  }
  if (arrival > deadline) return absl::DeadlineExceededError(absl::StrCat(name_, ": no audio for ", timeout_ms, " ms"));
  const MonoNs rec_arrival_ns = records.Peek()->arrival_ns;
  devicelog::v1::PcmRead read;
  const bool parsed = ParseRecord(*records.Peek(), &read);
  records.Next();
  if (!parsed) return absl::DataLossError(absl::StrCat(name_, ": a logged read that does not parse"));
  const size_t frame_bytes = BytesPerSample(format_) * static_cast<size_t>(channels_);
  if (read.channels() != static_cast<uint32_t>(channels_) || read.payload().size() != frame_bytes * static_cast<size_t>(read.frames())) {
    return absl::DataLossError(absl::StrCat(name_, ": a logged read of another shape than the PCM's"));
  }
  raw_ = std::move(*read.mutable_payload());
  PcmRead r;
  r.raw = std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(raw_.data()), raw_.size());
  r.frames = read.frames();
  r.have_ts = read.htimestamp_ns() != 0;
  r.ts_ns = read.htimestamp_ns();
  r.avail_after = read.htimestamp_avail();
  r.queued = read.queued();
  r.counted_ns = read.counted_ns();
  r.arrival_ns = rec_arrival_ns;
  // An overrun the live capture recovered before this read: the same accounting follows.
  r.xruns = static_cast<int64_t>(read.xruns());
  return r;
}

}  // namespace

PcmCapture::PcmCapture(PcmConfig config, std::unique_ptr<PcmSource> source)
    : config_(std::move(config)), source_(std::move(source)), channels_(source_->channels()), log_(config_.log) {
  config_.pcm = source_->name();
  config_.period_frames = source_->period_frames();
}

PcmCapture::~PcmCapture() = default;

absl::StatusOr<std::unique_ptr<PcmCapture>> PcmCapture::Open(const PcmConfig& config) {
  std::unique_ptr<PcmSource> source;
  if (config.replay != nullptr) {
    if (config.clock == nullptr) return absl::InvalidArgumentError(absl::StrCat(config.pcm, ": a replay needs its clock"));
    source = std::make_unique<LoggedPcm>(config);
  } else {
    auto opened = config.open_source ? config.open_source(config) : AlsaPcm::Open(config);
    if (!opened.ok()) return opened.status();
    source = *std::move(opened);
  }
  return std::unique_ptr<PcmCapture>(new PcmCapture(config, std::move(source)));
}

PcmPeriod PcmCapture::FromRead(const PcmRead& r) {
  PcmPeriod p;
  p.channels = channels_;
  p.format = config_.format;
  p.raw.assign(r.raw.begin(), r.raw.end());
  const double ns_per_sample = 1e9 / config_.rate;
  if (r.have_ts) {
    p.timestamp_ns = r.ts_ns - static_cast<MonoNs>(std::llround(static_cast<double>(r.avail_after + r.frames) * ns_per_sample));
  } else {
    p.timestamp_from_read = true;
    ++stats_.read_timestamps;
    p.timestamp_ns = r.counted_ns - static_cast<MonoNs>(std::llround(static_cast<double>(r.queued + r.frames) * ns_per_sample));
  }
  if (log_ != nullptr && log_->enabled()) {
    devicelog::v1::PcmRead read;
    read.set_pcm(config_.pcm);
    read.set_format(SampleFormatName(config_.format));
    read.set_rate(static_cast<uint32_t>(config_.rate));
    read.set_channels(static_cast<uint32_t>(channels_));
    read.set_frames(r.frames);
    if (r.have_ts) {
      read.set_htimestamp_ns(r.ts_ns);
      read.set_htimestamp_avail(r.avail_after);
    } else {
      read.set_queued(r.queued);
      read.set_counted_ns(r.counted_ns);
    }
    read.set_xruns(static_cast<uint64_t>(stats_.xruns));
    const size_t used = BytesPerSample(config_.format) * static_cast<size_t>(channels_) * static_cast<size_t>(r.frames);
    auto payload = std::make_shared<const std::string>(reinterpret_cast<const char*>(r.raw.data()), used);
    RecordSeam(log_, r.arrival_ns, r.have_ts ? r.ts_ns : 0, read, std::move(payload));
  }
  return p;
}

absl::StatusOr<PcmPeriod> PcmCapture::Read(int timeout_ms) {
  if (before_read_) before_read_();
  absl::StatusOr<PcmRead> r = source_->Read(timeout_ms);
  if (!r.ok()) return r.status();
  // Marked, not measured: the samples it lost are timed by the core (duet/time/sample_index.h).
  const bool xrun = r->xruns > stats_.xruns || r->resumed;
  stats_.xruns = std::max(stats_.xruns, r->xruns);
  PcmPeriod p = FromRead(*r);  // logs the count with this read
  p.xrun_before = xrun;
  p.first_sample = read_total_;
  read_total_ += p.frames();
  ++stats_.periods;
  return p;
}

struct PcmPlayback::Handle {
  snd_pcm_t* pcm = nullptr;
  ~Handle() {
    if (pcm != nullptr) {
      snd_pcm_drain(pcm);
      snd_pcm_close(pcm);
    }
  }
};

PcmPlayback::PcmPlayback(std::unique_ptr<Handle> handle, std::string name, int channels)
    : handle_(std::move(handle)), name_(std::move(name)), channels_(channels) {}

PcmPlayback::~PcmPlayback() = default;

absl::StatusOr<std::unique_ptr<PcmPlayback>> PcmPlayback::Open(const std::string& name, int channels, int rate) {
  auto h = std::make_unique<Handle>();
  int err = snd_pcm_open(&h->pcm, name.c_str(), SND_PCM_STREAM_PLAYBACK, 0);
  if (err < 0) {
    h->pcm = nullptr;
    return AlsaError(err, "snd_pcm_open", name);
  }
  // 100 ms of latency, with resampling and format conversion allowed (an output, not a clock).
  if ((err = snd_pcm_set_params(h->pcm, SND_PCM_FORMAT_FLOAT_LE, SND_PCM_ACCESS_RW_INTERLEAVED,
                                static_cast<unsigned>(channels), static_cast<unsigned>(rate), 1, 100000)) < 0) {
    return AlsaError(err, "snd_pcm_set_params", name);
  }
  return std::unique_ptr<PcmPlayback>(new PcmPlayback(std::move(h), name, channels));
}

absl::StatusOr<int64_t> PcmPlayback::Delay() {
  snd_pcm_sframes_t delay = 0;
  const int err = snd_pcm_delay(handle_->pcm, &delay);
  if (err < 0) return absl::UnavailableError(absl::StrCat(name_, ": snd_pcm_delay: ", snd_strerror(err)));
  return static_cast<int64_t>(delay);
}

absl::Status PcmPlayback::Write(const float* frames, int64_t n) {
  while (n > 0) {
    const snd_pcm_sframes_t w = snd_pcm_writei(handle_->pcm, frames, static_cast<snd_pcm_uframes_t>(n));
    if (w < 0) {
      if (w == -EPIPE) ++underruns_;
      if (snd_pcm_recover(handle_->pcm, static_cast<int>(w), 1) < 0) {
        return absl::UnavailableError(absl::StrCat(name_, ": ", snd_strerror(static_cast<int>(w))));
      }
      continue;
    }
    frames += w * channels_;
    n -= w;
  }
  return absl::OkStatus();
}

}  // namespace duet
