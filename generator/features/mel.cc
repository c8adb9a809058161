#include "generator/features/mel.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"
#include "generator/features/audio_io.h"

namespace duet::features {
namespace {

constexpr double kPi = std::numbers::pi;

// In-place iterative radix-2 FFT; size must be a power of two.
void Fft(std::vector<std::complex<double>>& a) {
  const size_t n = a.size();
  for (size_t i = 1, j = 0; i < n; ++i) {
    size_t bit = n >> 1;
    for (; j & bit; bit >>= 1) j ^= bit;
    j ^= bit;
    if (i < j) std::swap(a[i], a[j]);
  }
  for (size_t len = 2; len <= n; len <<= 1) {
    const std::complex<double> w = std::polar(1.0, -2 * kPi / static_cast<double>(len));
    for (size_t i = 0; i < n; i += len) {
      std::complex<double> wk = 1;
      for (size_t k = 0; k < len / 2; ++k) {
        const std::complex<double> u = a[i + k], v = a[i + k + len / 2] * wk;
        a[i + k] = u + v;
        a[i + k + len / 2] = u - v;
        wk *= w;
      }
    }
  }
}

// Reflect padding as numpy.pad(mode='reflect'): index -1 is sample 1, n is sample n-2.
double Reflect(const std::vector<float>& x, int64_t i) {
  const int64_t n = static_cast<int64_t>(x.size());
  if (n == 1) return x[0];
  const int64_t period = 2 * (n - 1);
  i %= period;
  if (i < 0) i += period;
  if (i >= n) i = period - i;
  return x[static_cast<size_t>(i)];
}

}  // namespace

double HzToMel(double hz) {
  constexpr double kSp = 200.0 / 3;
  constexpr double kMinLogHz = 1000.0;
  const double min_log_mel = kMinLogHz / kSp;
  const double logstep = std::log(6.4) / 27.0;
  return hz >= kMinLogHz ? min_log_mel + std::log(hz / kMinLogHz) / logstep : hz / kSp;
}

double MelToHz(double mel) {
  constexpr double kSp = 200.0 / 3;
  const double min_log_mel = 1000.0 / kSp;
  const double logstep = std::log(6.4) / 27.0;
  return mel >= min_log_mel ? 1000.0 * std::exp(logstep * (mel - min_log_mel)) : kSp * mel;
}

std::vector<std::vector<double>> MelFilters(int sample_rate, const MelConfig& c) {
  const int bins = c.n_fft / 2 + 1;
  std::vector<double> pts(static_cast<size_t>(c.n_mels + 2));
  const double m0 = HzToMel(c.fmin_hz), m1 = HzToMel(c.fmax_hz);
  for (int i = 0; i < c.n_mels + 2; ++i) pts[static_cast<size_t>(i)] = MelToHz(m0 + (m1 - m0) * i / (c.n_mels + 1));
  std::vector<std::vector<double>> w(static_cast<size_t>(c.n_mels), std::vector<double>(static_cast<size_t>(bins), 0.0));
  for (int m = 0; m < c.n_mels; ++m) {
    const double lo = pts[static_cast<size_t>(m)], mid = pts[static_cast<size_t>(m + 1)], hi = pts[static_cast<size_t>(m + 2)];
    const double enorm = 2.0 / (hi - lo);
    for (int k = 0; k < bins; ++k) {
      const double f = static_cast<double>(k) * sample_rate / c.n_fft;
      const double v = std::max(0.0, std::min((f - lo) / (mid - lo), (hi - f) / (hi - mid)));
      w[static_cast<size_t>(m)][static_cast<size_t>(k)] = v * enorm;
    }
  }
  return w;
}

absl::StatusOr<std::vector<std::vector<float>>> LogMel(const std::vector<float>& input, int input_rate,
                                                       const MelConfig& c) {
  if (input_rate <= 0 || c.fps <= 0) return absl::InvalidArgumentError("sample rate and fps must be positive");
  // Every input at the one analysis rate: n_fft is then the same 43 ms window whatever the file.
  std::vector<float> resampled;
  const std::vector<float>* in = &input;
  int sample_rate = input_rate;
  if (c.analysis_rate > 0 && input_rate != c.analysis_rate) {
    DUET_ASSIGN_OR_RETURN(resampled, Resample(input, input_rate, c.analysis_rate));
    in = &resampled;
    sample_rate = c.analysis_rate;
  }
  const std::vector<float>& x = *in;
  if (c.n_fft < 16 || (c.n_fft & (c.n_fft - 1)) != 0) return absl::InvalidArgumentError("n_fft must be a power of two");
  if (c.fmax_hz > sample_rate / 2.0 + 1e-9) {
    return absl::InvalidArgumentError(absl::StrCat("fmax ", c.fmax_hz, " Hz is above Nyquist at ", sample_rate, " Hz"));
  }
  const double hop = sample_rate / c.fps;
  const int64_t frames = x.empty() ? 0 : static_cast<int64_t>(std::ceil(static_cast<double>(x.size()) / hop - 1e-9));
  const auto filters = MelFilters(sample_rate, c);
  std::vector<double> window(static_cast<size_t>(c.n_fft));
  for (int n = 0; n < c.n_fft; ++n) window[static_cast<size_t>(n)] = 0.5 - 0.5 * std::cos(2 * kPi * n / c.n_fft);
  std::vector<std::vector<float>> out(static_cast<size_t>(frames), std::vector<float>(static_cast<size_t>(c.n_mels)));
  std::vector<std::complex<double>> buf(static_cast<size_t>(c.n_fft));
  std::vector<double> power(static_cast<size_t>(c.n_fft / 2 + 1));
  for (int64_t t = 0; t < frames; ++t) {
    const int64_t centre = std::llround(static_cast<double>(t) * hop);
    const int64_t start = centre - c.n_fft / 2;
    for (int n = 0; n < c.n_fft; ++n) {
      buf[static_cast<size_t>(n)] = Reflect(x, start + n) * window[static_cast<size_t>(n)];
    }
    Fft(buf);
    for (size_t k = 0; k < power.size(); ++k) power[k] = std::norm(buf[k]);
    for (int m = 0; m < c.n_mels; ++m) {
      double e = 0;
      const auto& w = filters[static_cast<size_t>(m)];
      for (size_t k = 0; k < power.size(); ++k) e += w[k] * power[k];
      out[static_cast<size_t>(t)][static_cast<size_t>(m)] = static_cast<float>(std::log(std::max(e, c.floor)));
    }
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<float>>> LogMelFromWav(const std::string& path, const MelConfig& c) {
  DUET_ASSIGN_OR_RETURN(const Audio audio, ReadAudio(path));
  DUET_ASSIGN_OR_RETURN(const std::vector<float> mono, Mixdown(audio));
  return LogMel(mono, audio.sample_rate, c);
}

}  // namespace duet::features
