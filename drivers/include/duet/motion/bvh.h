#pragma once
// BVH motion files for any skeleton: 3 or 6 channels per joint, any rotation order, tabs or
// spaces; forward kinematics over the hierarchy.

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/motion/rotation.h"

namespace duet::motion {

enum class ChannelType { kXposition = 0, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

struct Joint {
  std::string name;
  int parent = -1;                     // index into Skeleton::joints; -1 for the root
  Vec3 offset{};
  std::vector<ChannelType> channels;
  int first_channel = 0;               // index of its first value in a frame
  bool has_end_site = false;
  Vec3 end_site{};
  // Derived: which position channel (0-2) each axis has, or -1; rotation axes in channel order.
  std::array<int, 3> position_channel{-1, -1, -1};
  std::array<int, 3> rotation_axes{};
  std::array<int, 3> rotation_channel{-1, -1, -1};
  int rotation_count = 0;
};

struct Skeleton {
  std::vector<Joint> joints;           // parents before children (file order)
  int channel_count = 0;
  int Find(std::string_view name) const;
};

struct Bvh {
  Skeleton skeleton;
  double frame_time = 1.0 / 30.0;      // seconds
  std::vector<std::vector<double>> frames;  // channel values, file order; degrees for rotations
};

// INVALID_ARGUMENT naming the line for anything malformed.
absl::StatusOr<Bvh> ParseBvh(std::string_view text);
absl::StatusOr<Bvh> ReadBvhFile(const std::string& path);
// Writes with enough digits that parsing it back returns the same doubles to 1e-9.
std::string WriteBvh(const Bvh& bvh);

// `in` at another frame time: frame k is at k * frame_time, rotations slerped (along the
// geodesic between the two nearest frames' joint rotations), positions linear; the last output
// frame is the last at or before the input's end; a frame time within 10 ppm of `frame_time` (a
// file's 0.0333333 for 1/30) is taken as equal, the frames kept. INVALID_ARGUMENT for a frame time
// that is not positive.
absl::StatusOr<Bvh> ResampleBvh(const Bvh& in, double frame_time);

// One frame as joint-local transforms.
struct Pose {
  std::vector<Mat3> rotation;          // parent-relative rotation of each joint
  std::vector<Vec3> translation;       // parent-relative position (position channels, else offset)
};

Pose PoseFromFrame(const Skeleton& s, const std::vector<double>& frame);
// Channel values for a pose; `previous` (optional) keeps Euler angles continuous with it.
std::vector<double> FrameFromPose(const Skeleton& s, const Pose& pose,
                                  const std::vector<double>* previous = nullptr);
// World positions of every joint.
std::vector<Vec3> ForwardKinematics(const Skeleton& s, const Pose& pose);

}  // namespace duet::motion
