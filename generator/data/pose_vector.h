#pragma once
// The per-frame pose vector the body model learns, built on the paper's representation
// (generator/motion/representation.h):
//
//   [ paper features (MotionCodec: LDA root encoding + previous-frame-relative exp maps)
//   | anchors: the root's heading-free rotation and every joint's parent-relative rotation as
//     plain exp maps, and the heading since the window's first frame (radians, unwrapped) ]
//
// The paper's channels carry the dynamics; the anchors keep a long preview from drifting: a
// sampled delta that is off by a tenth of a degree a frame would otherwise add up to a
// half-turn over a minute. Decode reads orientation from the anchors and integrates only the
// root's ground velocity, as LDA does.

#include <vector>

#include "generator/motion/representation.h"

namespace duet::gen {

// Where an actor's root is on the ground and which way it faces, per frame.
struct RootTrack {
  std::vector<double> x, z;   // BVH units
  std::vector<double> yaw;    // radians, unwrapped (continuous over the take)
};

class PoseVectorCodec {
 public:
  explicit PoseVectorCodec(motion::Skeleton skeleton);
  int dims() const { return dims_; }
  int heading_index() const { return dims_ - 1; }
  const motion::Skeleton& skeleton() const { return codec_.skeleton(); }

  // Whole take: [T][dims] with the heading relative to frame 0, and the root track.
  std::vector<std::vector<float>> Encode(const std::vector<std::vector<double>>& bvh_frames,
                                         RootTrack* track = nullptr) const;
  // BVH channel frames from pose vectors, starting at ground position (x0, z0) facing yaw0
  // (the heading channel is added to yaw0).
  std::vector<std::vector<double>> Decode(const std::vector<std::vector<float>>& vectors, double x0,
                                          double z0, double yaw0, double anchor_gain = kDefaultAnchorGain) const;
  static constexpr double kDefaultAnchorGain = 0.1;

 private:
  motion::MotionCodec codec_;
  std::vector<int> rotated_;  // joints with rotation channels, root excluded (codec order)
  int dims_ = 0;
};

// Re-expresses a window's heading channel relative to its frame `first`.
void RebaseHeading(std::vector<std::vector<float>>* vectors, int heading_index, size_t first);

}  // namespace duet::gen
