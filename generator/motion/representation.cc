#include "generator/motion/representation.h"

#include <cmath>
#include <numbers>

namespace duet::motion {
namespace {

constexpr double kPi = std::numbers::pi;

Mat3 YawMatrix(double radians) { return AxisRotation(1, radians * 180.0 / kPi); }

double WrapPi(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a <= -kPi) a += 2 * kPi;
  return a;
}

constexpr int kRootDims = 7;  // height, vx, vz, yaw rate, rest rotation delta (3)

}  // namespace

double HeadingYaw(const Mat3& r) {
  const Vec3 fwd = r * Vec3{0, 0, 1};
  return std::atan2(fwd[0], fwd[2]);
}

MotionCodec::MotionCodec(Skeleton skeleton) : skeleton_(std::move(skeleton)) {
  for (size_t i = 1; i < skeleton_.joints.size(); ++i) {
    const Joint& j = skeleton_.joints[i];
    if (j.rotation_count == 3) rotated_.push_back(static_cast<int>(i));
    for (int a = 0; a < 3; ++a) {
      if (j.position_channel[static_cast<size_t>(a)] >= 0) extra_positions_.emplace_back(static_cast<int>(i), a);
    }
  }
  dims_ = kRootDims + 3 * static_cast<int>(rotated_.size()) + static_cast<int>(extra_positions_.size());
}

std::vector<std::string> MotionCodec::FeatureNames() const {
  std::vector<std::string> n = {"root_height", "root_dx_heading", "root_dz_heading", "root_dyaw",
                                "root_drot_x", "root_drot_y", "root_drot_z"};
  for (int j : rotated_) {
    for (const char* a : {"_drot_x", "_drot_y", "_drot_z"}) n.push_back(skeleton_.joints[static_cast<size_t>(j)].name + a);
  }
  for (const auto& [j, a] : extra_positions_) {
    n.push_back(skeleton_.joints[static_cast<size_t>(j)].name + "_pos_" + "xyz"[a]);
  }
  return n;
}

MotionFeatures MotionCodec::Encode(const std::vector<std::vector<double>>& frames) const {
  MotionFeatures out;
  std::vector<Mat3> prev(skeleton_.joints.size(), Mat3::Identity());
  Mat3 prev_rest = Mat3::Identity();
  Vec3 prev_pos{};
  double prev_yaw = 0;
  for (size_t t = 0; t < frames.size(); ++t) {
    const Pose pose = PoseFromFrame(skeleton_, frames[t]);
    std::vector<double> f;
    f.reserve(static_cast<size_t>(dims_));
    const Mat3& root_rot = pose.rotation[0];
    const Vec3& pos = pose.translation[0];
    const double yaw = HeadingYaw(root_rot);
    const Mat3 rest = YawMatrix(-yaw) * root_rot;
    if (t == 0) {
      out.x0 = pos[0];
      out.z0 = pos[2];
      out.yaw0 = yaw;
      prev_pos = pos;
      prev_yaw = yaw;
    }
    const Vec3 v = YawMatrix(-yaw) * Vec3{pos[0] - prev_pos[0], 0, pos[2] - prev_pos[2]};
    f.push_back(pos[1]);
    f.push_back(v[0]);
    f.push_back(v[2]);
    f.push_back(WrapPi(yaw - prev_yaw));
    const Vec3 dr = LogMap(Transpose(prev_rest) * rest);
    f.insert(f.end(), dr.begin(), dr.end());
    for (int j : rotated_) {
      const auto ju = static_cast<size_t>(j);
      const Vec3 d = LogMap(Transpose(prev[ju]) * pose.rotation[ju]);
      f.insert(f.end(), d.begin(), d.end());
      prev[ju] = pose.rotation[ju];
    }
    for (const auto& [j, a] : extra_positions_) f.push_back(pose.translation[static_cast<size_t>(j)][static_cast<size_t>(a)]);
    prev_rest = rest;
    prev_pos = pos;
    prev_yaw = yaw;
    out.frames.push_back(std::move(f));
  }
  return out;
}

std::vector<std::vector<double>> MotionCodec::Decode(const MotionFeatures& in) const {
  std::vector<std::vector<double>> frames;
  std::vector<Mat3> rot(skeleton_.joints.size(), Mat3::Identity());
  Mat3 rest = Mat3::Identity();
  Vec3 pos{in.x0, 0, in.z0};
  double yaw = in.yaw0;
  Pose pose;
  pose.rotation.assign(skeleton_.joints.size(), Mat3::Identity());
  pose.translation.resize(skeleton_.joints.size());
  for (size_t i = 0; i < skeleton_.joints.size(); ++i) pose.translation[i] = skeleton_.joints[i].offset;
  for (size_t t = 0; t < in.frames.size(); ++t) {
    const std::vector<double>& f = in.frames[t];
    yaw += f[3];
    const Vec3 step = YawMatrix(yaw) * Vec3{f[1], 0, f[2]};
    pos = {pos[0] + step[0], f[0], pos[2] + step[2]};
    rest = rest * ExpMap({f[4], f[5], f[6]});
    pose.rotation[0] = YawMatrix(yaw) * rest;
    pose.translation[0] = pos;
    size_t k = kRootDims;
    for (int j : rotated_) {
      const auto ju = static_cast<size_t>(j);
      rot[ju] = rot[ju] * ExpMap({f[k], f[k + 1], f[k + 2]});
      pose.rotation[ju] = rot[ju];
      k += 3;
    }
    for (const auto& [j, a] : extra_positions_) pose.translation[static_cast<size_t>(j)][static_cast<size_t>(a)] = f[k++];
    frames.push_back(FrameFromPose(skeleton_, pose, frames.empty() ? nullptr : &frames.back()));
  }
  return frames;
}

}  // namespace duet::motion
