#include "generator/data/pose_vector.h"

#include <cmath>
#include <numbers>

namespace duet::gen {
namespace {

using motion::Mat3;
using motion::Vec3;

Mat3 Yaw(double radians) { return motion::AxisRotation(1, radians * 180.0 / std::numbers::pi); }

constexpr int kRootDims = 7;  // the codec's root block

}  // namespace

PoseVectorCodec::PoseVectorCodec(motion::Skeleton skeleton) : codec_(std::move(skeleton)) {
  const motion::Skeleton& s = codec_.skeleton();
  for (size_t i = 1; i < s.joints.size(); ++i) {
    if (s.joints[i].rotation_count == 3) rotated_.push_back(static_cast<int>(i));
  }
  dims_ = codec_.dims() + 3 + 3 * static_cast<int>(rotated_.size()) + 1;
}

std::vector<std::vector<float>> PoseVectorCodec::Encode(const std::vector<std::vector<double>>& frames,
                                                        RootTrack* track) const {
  const motion::MotionFeatures paper = codec_.Encode(frames);
  const motion::Skeleton& s = codec_.skeleton();
  std::vector<std::vector<float>> out;
  out.reserve(frames.size());
  double yaw0 = 0, yaw = 0, previous = 0;
  for (size_t t = 0; t < frames.size(); ++t) {
    const motion::Pose pose = motion::PoseFromFrame(s, frames[t]);
    const double raw = motion::HeadingYaw(pose.rotation[0]);
    if (t == 0) {
      yaw0 = yaw = raw;
    } else {
      yaw += std::remainder(raw - previous, 2 * std::numbers::pi);
    }
    previous = raw;
    if (track != nullptr) {
      track->x.push_back(pose.translation[0][0]);
      track->z.push_back(pose.translation[0][2]);
      track->yaw.push_back(yaw);
    }
    std::vector<float> v;
    v.reserve(static_cast<size_t>(dims_));
    for (double f : paper.frames[t]) v.push_back(static_cast<float>(f));
    const Vec3 rest = motion::LogMap(Yaw(-raw) * pose.rotation[0]);
    for (double c : rest) v.push_back(static_cast<float>(c));
    for (int j : rotated_) {
      const Vec3 w = motion::LogMap(pose.rotation[static_cast<size_t>(j)]);
      for (double c : w) v.push_back(static_cast<float>(c));
    }
    v.push_back(static_cast<float>(yaw - yaw0));
    out.push_back(std::move(v));
  }
  return out;
}

std::vector<std::vector<double>> PoseVectorCodec::Decode(const std::vector<std::vector<float>>& vectors,
                                                         double x0, double z0, double yaw0, double gain) const {
  const motion::Skeleton& s = codec_.skeleton();
  motion::Pose pose;
  pose.rotation.assign(s.joints.size(), Mat3::Identity());
  pose.translation.resize(s.joints.size());
  for (size_t i = 0; i < s.joints.size(); ++i) pose.translation[i] = s.joints[i].offset;
  // Non-root position channels sit after the codec's rotation deltas.
  std::vector<std::pair<int, int>> extra;
  for (size_t i = 1; i < s.joints.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      if (s.joints[i].position_channel[static_cast<size_t>(a)] >= 0) extra.emplace_back(static_cast<int>(i), a);
    }
  }
  std::vector<std::vector<double>> frames;
  frames.reserve(vectors.size());
  // Follow the delta, then move `gain` of the way to the anchor.
  auto blend = [gain](const Mat3& previous, const Vec3& delta, const Vec3& anchor, bool first) {
    const Mat3 target = motion::ExpMap(anchor);
    if (first) return target;
    const Mat3 followed = previous * motion::ExpMap(delta);
    const Vec3 w = motion::LogMap(motion::Transpose(followed) * target);
    return followed * motion::ExpMap({gain * w[0], gain * w[1], gain * w[2]});
  };
  double x = x0, z = z0, heading = 0;
  Mat3 rest = Mat3::Identity();
  std::vector<Mat3> joint(rotated_.size(), Mat3::Identity());
  for (size_t t = 0; t < vectors.size(); ++t) {
    const std::vector<float>& v = vectors[t];
    const auto at = [&v](size_t k) { return Vec3{v[k], v[k + 1], v[k + 2]}; };
    const double anchor_heading = v[static_cast<size_t>(heading_index())];
    heading = t == 0 ? anchor_heading : heading + v[3] + gain * (anchor_heading - (heading + v[3]));
    const double yaw = yaw0 + heading;
    if (t > 0) {  // frame 0's velocity is measured from itself
      const Vec3 step = Yaw(yaw) * Vec3{v[1], 0, v[2]};
      x += step[0];
      z += step[2];
    }
    size_t k = static_cast<size_t>(codec_.dims());
    rest = blend(rest, at(4), at(k), t == 0);
    pose.rotation[0] = Yaw(yaw) * rest;
    pose.translation[0] = {x, v[0], z};
    k += 3;
    for (size_t r = 0; r < rotated_.size(); ++r) {
      joint[r] = blend(joint[r], at(kRootDims + 3 * r), at(k), t == 0);
      pose.rotation[static_cast<size_t>(rotated_[r])] = joint[r];
      k += 3;
    }
    size_t e = kRootDims + 3 * rotated_.size();
    for (const auto& [j, a] : extra) pose.translation[static_cast<size_t>(j)][static_cast<size_t>(a)] = v[e++];
    frames.push_back(motion::FrameFromPose(s, pose, frames.empty() ? nullptr : &frames.back()));
  }
  return frames;
}

void RebaseHeading(std::vector<std::vector<float>>* vectors, int heading_index, size_t first) {
  if (first >= vectors->size()) return;
  const float base = (*vectors)[first][static_cast<size_t>(heading_index)];
  for (auto& v : *vectors) v[static_cast<size_t>(heading_index)] -= base;
}

}  // namespace duet::gen
