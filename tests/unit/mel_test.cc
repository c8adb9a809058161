#include "generator/features/mel.h"
#include "generator/features/audio_io.h"

#include <gtest/gtest.h>

#include <cmath>

namespace duet::features {
namespace {

// Slaney mel scale worked independently: linear 0-1 kHz at 3 mels per 200 Hz, then
// logarithmic with 27 mels per factor 6.4.
double SlaneyMel(double hz) { return hz < 1000 ? hz * 3 / 200 : 15 + std::log(hz / 1000) * 27 / std::log(6.4); }

TEST(MelTest, ScaleMatchesSlaney) {
  for (double hz : {0.0, 100.0, 999.0, 1000.0, 2500.0, 8000.0}) {
    EXPECT_NEAR(HzToMel(hz), SlaneyMel(hz), 1e-9);
    EXPECT_NEAR(MelToHz(HzToMel(hz)), hz, 1e-6);
  }
}

TEST(MelTest, FrameCountIsCeilOfLengthOverHop) {
  for (int rate : {48000, 16000, 44100}) {
    const double hop = rate / 30.0;
    for (size_t n : {size_t{1}, size_t{1599}, size_t{1600}, size_t{1601}, size_t{48000}, size_t{100000}}) {
      auto f = LogMel(std::vector<float>(n, 0.0f), rate).value();
      EXPECT_EQ(f.size(), static_cast<size_t>(std::ceil(static_cast<double>(n) / hop - 1e-9))) << rate << " " << n;
    }
  }
  EXPECT_TRUE(LogMel({}, 48000).value().empty());
  // Resampled to the analysis rate first, an 8 kHz file is fine; computed at its own rate, fmax
  // 8 kHz would lie above its Nyquist.
  EXPECT_TRUE(LogMel(std::vector<float>(100), 8000).ok());
  EXPECT_FALSE(LogMel(std::vector<float>(100), 8000, {.analysis_rate = 0}).ok());
}

TEST(MelTest, SilenceGivesTheFloor) {
  auto f = LogMel(std::vector<float>(48000, 0.0f), 48000).value();
  for (const auto& frame : f) {
    for (float v : frame) EXPECT_FLOAT_EQ(v, static_cast<float>(std::log(1e-10)));
  }
}

TEST(MelTest, PureToneLandsInItsBandAtItsLevel) {
  const int fs = 48000, n_fft = 2048;
  // A tone on FFT bin 43 (1007.8 Hz) with amplitude 0.5.
  const int bin = 43;
  const double hz = static_cast<double>(bin) * fs / n_fft, amp = 0.5;
  std::vector<float> x(fs);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(amp * std::sin(2 * M_PI * hz * static_cast<double>(i) / fs));
  auto f = LogMel(x, fs).value();
  const auto& mid = f[15];
  const int best = static_cast<int>(std::max_element(mid.begin(), mid.end()) - mid.begin());
  // The band whose triangle covers the tone most, from the Slaney scale directly.
  const double m_max = SlaneyMel(8000);
  auto centre = [&](int m) {
    const double mel = m_max * (m + 1) / 28.0;
    return mel < 15 ? mel * 200 / 3 : 1000 * std::exp((mel - 15) * std::log(6.4) / 27);
  };
  auto weight = [&](int m, double f_hz) {
    const double lo = centre(m - 1), c = centre(m), hi = centre(m + 1);
    return std::max(0.0, std::min((f_hz - lo) / (c - lo), (hi - f_hz) / (hi - c))) * 2 / (hi - lo);
  };
  int expected = 0;
  for (int m = 1; m < 27; ++m) {
    if (weight(m, hz) > weight(expected, hz)) expected = m;
  }
  EXPECT_EQ(best, expected);
  // Level: a periodic Hann window puts (A N / 4)^2 on the tone's bin and (A N / 8)^2 on each
  // neighbour of the one-sided power spectrum.
  const double df = static_cast<double>(fs) / n_fft;
  const double p0 = std::pow(amp * n_fft / 4, 2), p1 = std::pow(amp * n_fft / 8, 2);
  const double want = weight(expected, hz) * p0 + (weight(expected, hz - df) + weight(expected, hz + df)) * p1;
  EXPECT_NEAR(mid[static_cast<size_t>(best)], std::log(want), 0.01);
}

// One signal recorded at 16, 44.1 and 48 kHz gives the same features: each is resampled to 48 kHz
// before the mel. Before, n_fft 2048 was 128 ms at 16 kHz and 43 ms at 48 kHz.
TEST(MelTest, FeaturesDoNotDependOnTheFilesRate) {
  // Speech-like: partials from 150 Hz to 6 kHz under a 4 Hz syllable envelope and a pitch glide.
  auto signal = [](int fs) {
    std::vector<float> x(static_cast<size_t>(fs) * 3);
    for (size_t i = 0; i < x.size(); ++i) {
      const double t = static_cast<double>(i) / fs;
      // f0(t) = 150 + 40 sin(pi t): the phase is its integral.
      const double phase = 2 * M_PI * (150 * t - 40 / M_PI * std::cos(M_PI * t));
      const double env = 0.5 + 0.5 * std::sin(2 * M_PI * 4 * t);
      double v = 0;
      for (int k = 1; k <= 31; ++k) v += std::sin(k * phase) / k;  // harmonics up to 5.9 kHz
      x[i] = static_cast<float>(0.2 * env * v);
    }
    return x;
  };
  const auto reference = LogMel(signal(48000), 48000).value();
  for (int fs : {16000, 44100, 48000, 22050}) {
    const auto f = LogMel(signal(fs), fs).value();
    ASSERT_EQ(f.size(), reference.size()) << fs;
    // Mel power, away from the ends (the resampler's and the reflect padding's edges).
    double diff = 0, total = 0;
    for (size_t t = 2; t + 2 < f.size(); ++t) {
      for (size_t m = 0; m < f[t].size(); ++m) {
        diff += std::abs(std::exp(f[t][m]) - std::exp(reference[t][m]));
        total += std::exp(reference[t][m]);
      }
    }
    EXPECT_LT(diff / total, 0.01) << fs << " Hz: " << 100 * diff / total << " % of the mel power differs";
  }
  // Computed at its own rate, the 16 kHz file's features were another thing altogether.
  const auto native = LogMel(signal(16000), 16000, {.analysis_rate = 0}).value();
  double diff = 0, total = 0;
  for (size_t t = 2; t + 2 < native.size(); ++t) {
    for (size_t m = 0; m < native[t].size(); ++m) {
      diff += std::abs(std::exp(native[t][m]) - std::exp(reference[t][m]));
      total += std::exp(reference[t][m]);
    }
  }
  EXPECT_GT(diff / total, 0.05) << 100 * diff / total << " %";  // 9 % with this signal
}

TEST(MelTest, AResampledSignalKeepsItsLengthAndLevel) {
  std::vector<float> x(16000);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * 440 * static_cast<double>(i) / 16000));
  const auto up = Resample(x, 16000, 48000).value();
  ASSERT_EQ(up.size(), 48000u);
  double peak = 0;
  for (size_t i = 4800; i < 43200; ++i) peak = std::max(peak, std::abs(static_cast<double>(up[i])));
  EXPECT_NEAR(peak, 0.5, 0.005);
  // Aligned: no filter delay left in the output.
  for (size_t i : {size_t{12000}, size_t{24003}, size_t{30001}}) {
    EXPECT_NEAR(up[i], 0.5 * std::sin(2 * M_PI * 440 * static_cast<double>(i) / 48000), 0.01) << i;
  }
  EXPECT_EQ(Resample(x, 16000, 44100).value().size(), 44100u);
  EXPECT_FALSE(Resample(x, 0, 48000).ok());
}

}  // namespace
}  // namespace duet::features
