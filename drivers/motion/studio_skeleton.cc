#include "duet/motion/studio_skeleton.h"

namespace duet::motion {
namespace {

// (x, y, z)_bvh = C (x, y, z)_vicon
Mat3 C() {
  Mat3 c;
  c.m = {-1, 0, 0, 0, 0, 1, 0, 1, 0};
  return c;
}

Skeleton Build() {
  struct Def {
    const char* name;
    const char* parent;
    Vec3 offset;
    bool end_site;
    Vec3 end;
  };
  const Def defs[] = {
      {"Hips", nullptr, {0, 0, 0}, false, {}},
      {"Spine", "Hips", {0, 12, 0}, false, {}},
      {"Chest", "Spine", {0, 18, 0}, false, {}},
      {"Neck", "Chest", {0, 18, 0}, false, {}},
      {"Head", "Neck", {0, 10, 0}, true, {0, 14, 0}},
      {"LeftShoulder", "Chest", {8, 14, 0}, false, {}},
      {"LeftArm", "LeftShoulder", {10, 0, 0}, false, {}},
      {"LeftForeArm", "LeftArm", {0, -28, 0}, false, {}},
      {"LeftHand", "LeftForeArm", {0, -24, 0}, true, {0, -8, 0}},
      {"RightShoulder", "Chest", {-8, 14, 0}, false, {}},
      {"RightArm", "RightShoulder", {-10, 0, 0}, false, {}},
      {"RightForeArm", "RightArm", {0, -28, 0}, false, {}},
      {"RightHand", "RightForeArm", {0, -24, 0}, true, {0, -8, 0}},
      {"LeftUpLeg", "Hips", {10, -2, 0}, false, {}},
      {"LeftLeg", "LeftUpLeg", {0, -43, 0}, false, {}},
      {"LeftFoot", "LeftLeg", {0, -43, 0}, true, {0, -5, 12}},
      {"RightUpLeg", "Hips", {-10, -2, 0}, false, {}},
      {"RightLeg", "RightUpLeg", {0, -43, 0}, false, {}},
      {"RightFoot", "RightLeg", {0, -43, 0}, true, {0, -5, 12}},
  };
  Skeleton s;
  for (const Def& d : defs) {
    Joint j;
    j.name = d.name;
    j.parent = d.parent == nullptr ? -1 : s.Find(d.parent);
    j.offset = d.offset;
    j.has_end_site = d.end_site;
    j.end_site = d.end;
    j.first_channel = s.channel_count;
    if (j.parent < 0) {
      j.channels = {ChannelType::kXposition, ChannelType::kYposition, ChannelType::kZposition};
      j.position_channel = {0, 1, 2};
    }
    const int base = static_cast<int>(j.channels.size());
    for (ChannelType c : {ChannelType::kZrotation, ChannelType::kXrotation, ChannelType::kYrotation}) j.channels.push_back(c);
    j.rotation_axes = {2, 0, 1};
    j.rotation_channel = {base, base + 1, base + 2};
    j.rotation_count = 3;
    s.channel_count += static_cast<int>(j.channels.size());
    s.joints.push_back(std::move(j));
  }
  return s;
}

}  // namespace

const Skeleton& StudioSkeleton() {
  static const Skeleton s = Build();
  return s;
}

WorldPose ForwardKinematicsWorld(const Skeleton& s, const Pose& pose) {
  WorldPose w;
  w.rotation.resize(s.joints.size());
  w.position.resize(s.joints.size());
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const int parent = s.joints[i].parent;
    if (parent < 0) {
      w.rotation[i] = pose.rotation[i];
      w.position[i] = pose.translation[i];
    } else {
      const auto p = static_cast<size_t>(parent);
      w.rotation[i] = w.rotation[p] * pose.rotation[i];
      w.position[i] = w.position[p] + w.rotation[p] * pose.translation[i];
    }
  }
  return w;
}

Vec3 ViconToBvhPosition(const Vec3& mm) {
  const Vec3 v = C() * mm;
  return {v[0] / 10, v[1] / 10, v[2] / 10};
}
Vec3 BvhToViconPosition(const Vec3& cm) {
  const Vec3 v = Transpose(C()) * cm;
  return {v[0] * 10, v[1] * 10, v[2] * 10};
}
Mat3 ViconToBvhRotation(const Mat3& r) { return C() * r * Transpose(C()); }
Mat3 BvhToViconRotation(const Mat3& r) { return Transpose(C()) * r * C(); }

}  // namespace duet::motion
