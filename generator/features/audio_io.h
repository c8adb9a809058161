#pragma once
// Audio for the generator's features: a WAV (any rate, any channel count) read as channels, and
// libsoxr's resampler to the one analysis rate every feature is computed at, so that features do
// not depend on a file's rate.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet::features {

// The rate every log-mel is computed at (the default model's training audio).
inline constexpr int kAnalysisRate = 48000;

struct Audio {
  int sample_rate = 0;
  std::vector<std::vector<float>> channels;  // [channel][sample], in [-1, 1]
};

// NOT_FOUND for a file libsndfile cannot open, DATA_LOSS for a short read.
absl::StatusOr<Audio> ReadAudio(const std::string& path);
// A mono 16-bit WAV (the tools' and tests' output: speaker tracks, pairs). INTERNAL naming the
// path when it cannot be written.
absl::Status WriteMonoWav(const std::string& path, int sample_rate, const std::vector<float>& samples);
// The mean of the channels. INVALID_ARGUMENT for no channel.
absl::StatusOr<std::vector<float>> Mixdown(const Audio& audio);

// `x` at `from_hz` resampled to `to_hz` with libsoxr (high quality, linear phase, its delay
// removed): round(n * to / from) samples. A copy when the rates are equal. INVALID_ARGUMENT for a
// rate outside 1 Hz - 768 kHz.
absl::StatusOr<std::vector<float>> Resample(const std::vector<float>& x, int from_hz, int to_hz);

}  // namespace duet::features
