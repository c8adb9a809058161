#pragma once
// The model card's metrics as plain functions over per-frame values, each with a test on a case
// whose answer is known (tests/unit/generator_torch_test.cc, MetricsTest.*). Positions are in
// the model frame: centimetres, Y up, 30 fps unless `fps` says otherwise. docs/generator.md,
// "Metrics".

#include <array>
#include <vector>

#include "duet/motion/actions.h"
#include "duet/motion/rotation.h"

namespace duet::gen::metrics {

using Rows = std::vector<std::vector<double>>;

// Frechet distance between the Gaussians fitted to the rows of a and b (sample covariance):
// |mu_a - mu_b|^2 + tr(S_a + S_b - 2 (S_a^1/2 S_b S_a^1/2)^1/2). 0 for identical sets.
double Frechet(const Rows& a, const Rows& b);

// Mean Euclidean distance between `pairs` random pairs of rows (seeded).
double Diversity(const Rows& rows, int pairs = 2000, uint64_t seed = 7);
// Mean over inputs of the mean pairwise distance between the samples generated for that input,
// frame by frame: samples[input][sample] -> rows. 0 when each input has one sample.
double PerInputDiversity(const std::vector<std::vector<Rows>>& samples);

// Pearson correlation of a and b, each smoothed first by a centred box of 2 * half + 1 frames
// (the synchrony of speech energy and upper-body speed).
double SmoothedPearson(const std::vector<double>& a, const std::vector<double>& b, int half = 7);

// Fraction of frames where a foot is within 5 cm of the floor (its lowest point over the take)
// at this frame and the next and moves faster than 0.5 m/s over the ground, now and averaged
// over 5 frames. feet[t] = the feet's positions at frame t.
double FootSkate(const std::vector<std::vector<motion::Vec3>>& feet, double fps = 30);

// Ground travel in metres per minute: the length of the hips' ground path (x, z) after a
// one-second moving average applied twice (sway at 1 Hz and above is gone, a walk's path kept).
double GroundTravelPerMinute(const std::vector<motion::Vec3>& hips, double fps = 30);

// The fraction of frames whose action, read off the hips as the loader labels takes
// (motion::LabelActions), is the one asked for: do walking and sitting happen where the labels say.
double ActionAgreement(const std::vector<motion::Vec3>& hips, const std::vector<motion::Action>& labels, double fps = 30);

// For each stretch of at least a second where `standing[t]`, the farthest the hips' ground
// position gets from where the stretch began (metres); the mean over stretches, 0 without one.
double StandDrift(const std::vector<motion::Vec3>& hips, const std::vector<bool>& standing, double fps = 30);

// Mean |hip height - truth| over frames (cm).
double HipHeightError(const std::vector<motion::Vec3>& hips, const std::vector<motion::Vec3>& truth);
// Over the frames where `standing[t]`, the largest |hip height - standing_height| (cm); 0 without
// a standing frame.
double StandHipDeviation(const std::vector<motion::Vec3>& hips, const std::vector<bool>& standing, double standing_height);

// Blinks per minute of one eye's EyeBlink weight: a blink is a rise above 0.5 after the weight
// was below 0.3 (hysteresis, so a noisy closed eye is one blink).
double BlinksPerMinute(const std::vector<double>& blink_weight, double fps = 30);

}  // namespace duet::gen::metrics
