#pragma once
// 27-band log-mel features at 30 frames per second with librosa's semantics (the seed paper's
// audio input): n_fft 2048, periodic Hann window, centred frames with reflect padding, power
// spectrum, Slaney mel scale and Slaney-normalised filters (librosa htk=False, norm='slaney'),
// fmin 0, fmax 8 kHz, natural log with a floor.
//
// Every input is first resampled (libsoxr) to the analysis rate, 48 kHz, so that the features do
// not depend on the file's rate: n_fft 2048 is 43 ms whatever the input (at 16 kHz it would be
// 128 ms). Frame t is centred on sample round(t * fs / fps), so any rate keeps exactly 30 frames
// a second (at 48 kHz that is librosa's hop of 1600). A signal of n samples gives ceil(n / hop)
// frames: librosa's trailing frame (centred past the end) is dropped so frames match motion.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet::features {

struct MelConfig {
  int n_fft = 2048;
  int n_mels = 27;
  double fmin_hz = 0;
  double fmax_hz = 8000;
  double fps = 30;
  double floor = 1e-10;  // mel power floor before the log (silence gives log(floor))
  int analysis_rate = 48000;  // inputs at another rate are resampled to it; 0: none (tests)
};

// Slaney mel scale (librosa.hz_to_mel with htk=False).
double HzToMel(double hz);
double MelToHz(double mel);
// [n_mels][n_fft/2 + 1] filter weights.
std::vector<std::vector<double>> MelFilters(int sample_rate, const MelConfig& config);

// `samples` mono in [-1, 1] at `sample_rate`. Returns [frames][n_mels]. INVALID_ARGUMENT for a
// bad rate or config.
absl::StatusOr<std::vector<std::vector<float>>> LogMel(const std::vector<float>& samples,
                                                       int sample_rate, const MelConfig& config = {});
// Reads a WAV (any rate, any channel count: they are averaged) and computes its log-mel.
absl::StatusOr<std::vector<std::vector<float>>> LogMelFromWav(const std::string& path,
                                                              const MelConfig& config = {});

}  // namespace duet::features
