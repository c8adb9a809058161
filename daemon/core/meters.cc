#include "daemon/core/meters.h"

#include <algorithm>
#include <cmath>

namespace duet {

namespace {
constexpr double kFullScale = 2147483648.0;  // 2^31
constexpr double kClipLevel = 0.999;
}  // namespace

double LevelDbfs(double fraction_of_full_scale) {
  if (fraction_of_full_scale <= 0) return kMeterFloorDbfs;
  return std::max(kMeterFloorDbfs, 20.0 * std::log10(fraction_of_full_scale));
}

MeterAccumulator::MeterAccumulator(int sample_rate, std::vector<std::string> channel_names, double window_s)
    : rate_(sample_rate),
      names_(std::move(channel_names)),
      window_(std::max<int64_t>(1, std::llround(window_s * sample_rate))),
      sum2_(names_.size(), 0),
      peak_(names_.size(), 0),
      clips_(names_.size(), 0),
      has_selector_(names_.size() >= 2 && names_[0] == "main" && names_[1] == "backup"),
      selector_(sample_rate) {}

MeterWindow MeterAccumulator::Close() {
  MeterWindow w;
  w.first_sample = window_first_;
  w.samples = window_fill_;
  for (size_t c = 0; c < names_.size(); ++c) {
    MicMeterReading r;
    r.mic = names_[c];
    r.peak_dbfs = LevelDbfs(peak_[c]);
    r.rms_dbfs = LevelDbfs(window_fill_ > 0 ? std::sqrt(sum2_[c] / static_cast<double>(window_fill_)) : 0);
    r.clips = clips_[c];
    r.live = has_selector_ ? selector_.live() == names_[c] : c == 0;
    w.mics.push_back(std::move(r));
    sum2_[c] = 0;
    peak_[c] = 0;
  }
  window_first_ = -1;
  window_fill_ = 0;
  return w;
}

std::vector<MeterWindow> MeterAccumulator::Feed(const int32_t* samples, int channels, int64_t n, int64_t first_sample) {
  std::vector<MeterWindow> out;
  if (next_ >= 0 && first_sample != next_ && window_fill_ > 0) out.push_back(Close());
  // The live-mic decision runs on the same samples (it keeps windows of its own).
  if (has_selector_ && channels >= 2) {
    (void)selector_.Feed(samples, channels, n, selector_at_);
    selector_at_ += n;
  }
  const size_t used = std::min<size_t>(names_.size(), static_cast<size_t>(channels));
  for (int64_t i = 0; i < n; ++i) {
    if (window_first_ < 0) window_first_ = first_sample + i;
    const int32_t* frame = samples + i * channels;
    for (size_t c = 0; c < used; ++c) {
      const double v = std::abs(static_cast<double>(frame[c])) / kFullScale;
      sum2_[c] += v * v;
      peak_[c] = std::max(peak_[c], v);
      if (v >= kClipLevel) ++clips_[c];
    }
    if (++window_fill_ == window_) out.push_back(Close());
  }
  next_ = first_sample + n;
  return out;
}

}  // namespace duet
