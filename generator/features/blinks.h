#pragma once
// Eye blinks as a renewal process fitted to the training data.
//
// Speech audio does not say when a blink falls: the simulated actors blink every 3.7 s whatever
// is said, and people's blinks follow attention and dry eyes more than words. A face model
// regressed from audio therefore cannot place them; the default one made one-frame spikes that
// followed the voice (33 a minute on held-out takes against the data's 16, 5 on a real
// conversation). The generator instead keeps the network's eyelids between blinks, under the
// data's open-eye ceiling, and draws the blinks themselves from what the training data did: the
// intervals between consecutive blinks (resampled, so the rate and its spread are the data's) and
// the mean eyelid curve around a blink. Both eyes blink together, as people's do.

#include <cstdint>
#include <random>
#include <vector>

#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace duet::features {

struct BlinkModel {
  double fps = 30;
  std::vector<double> intervals_s;  // between consecutive blinks of one eye track, as in the data
  std::vector<float> shape;         // mean EyeBlink weight around a blink, one value a frame
  int onset = 0;                    // index in `shape` of the blink's rise through 0.5
  float open_ceiling = 0;           // the data's EyeBlink weights away from blinks: 95th percentile
  bool empty() const { return intervals_s.empty() || shape.empty(); }
  double per_minute() const;        // 60 / the mean interval; 0 when empty

  nlohmann::json ToJson() const;
  static absl::StatusOr<BlinkModel> FromJson(const nlohmann::json& j);
};

// The blinks in one eye's EyeBlink weights: the frame of each rise above 0.5 after the weight was
// below 0.3 (the rule of the blink-rate metric, so a noisy closed eye is one blink).
std::vector<int64_t> FindBlinks(const std::vector<float>& weights);

// From eye tracks at `fps` (one EyeBlink weight a frame each: every actor's left and right eye
// of every take). Empty when the tracks hold fewer than two blinks in any one track.
BlinkModel FitBlinks(const std::vector<std::vector<float>>& tracks, double fps);

// Onset frames for a track of `frames` frames: intervals drawn from the data's, the first a
// uniformly drawn part of one (as if the process had been running before frame 0).
std::vector<int64_t> DrawBlinkOnsets(const BlinkModel& m, int64_t frames, std::mt19937_64& rng);

// One eye track: the network's weights held under the open-eye ceiling, and the data's blink
// shape at each onset (the larger of the two where they meet). Same length as `generated`.
std::vector<float> WithBlinks(const BlinkModel& m, const std::vector<float>& generated,
                              const std::vector<int64_t>& onsets);

}  // namespace duet::features
