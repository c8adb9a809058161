#pragma once
// The generator's motion representation (seed paper section 3.2, LDA's root encoding):
//   root:   hip height, ground-plane velocity in the heading frame (2), yaw rate (radians per
//           frame), and the root's rotation with the heading removed, as below;
//   joints: each joint's parent-relative rotation expressed in the same joint's previous-frame
//           rotation, as an exponential map: log(R[t-1]^T R[t]) (R[-1] = identity);
//   extra:  any non-root position channels, as they are (constant bone lengths in most files).
// The first frame's ground position and heading are kept aside (`MotionFeatures::x0, z0,
// yaw0`), which is where a two-person model's relative placement comes from. Decode is the
// exact inverse. Y is up, as in BVH.

#include <string>
#include <vector>

#include "duet/motion/bvh.h"

namespace duet::motion {

struct MotionFeatures {
  std::vector<std::vector<double>> frames;  // [T][dims]
  double x0 = 0, z0 = 0;                    // ground position of the root at frame 0 (BVH units)
  double yaw0 = 0;                          // heading at frame 0, radians about +Y (0 = facing +Z)
};

class MotionCodec {
 public:
  explicit MotionCodec(Skeleton skeleton);
  int dims() const { return dims_; }
  const Skeleton& skeleton() const { return skeleton_; }
  std::vector<std::string> FeatureNames() const;

  MotionFeatures Encode(const std::vector<std::vector<double>>& frames) const;
  std::vector<std::vector<double>> Decode(const MotionFeatures& features) const;

 private:
  Skeleton skeleton_;
  std::vector<int> rotated_;       // joints with rotation channels, root excluded
  std::vector<std::pair<int, int>> extra_positions_;  // (joint, axis) of non-root position channels
  int dims_ = 0;
};

// Heading of a root rotation: yaw about +Y of its forward (+Z) axis, radians.
double HeadingYaw(const Mat3& root_rotation);

}  // namespace duet::motion
