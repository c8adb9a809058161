#pragma once
// The skeleton the simulated studio's actors move with, and the hierarchy export/ BVHs use for
// mocap objects named "<actor>_<joint>": 19 joints, Y up, centimetres, facing +Z at rest
// (the actor's left is +X). The root has six channels (position, then Z X Y rotation), every
// other joint three (Z X Y).

#include "duet/motion/bvh.h"

namespace duet::motion {

const Skeleton& StudioSkeleton();

// World transforms of every joint: rotation and position.
struct WorldPose {
  std::vector<Mat3> rotation;
  std::vector<Vec3> position;
};
WorldPose ForwardKinematicsWorld(const Skeleton& s, const Pose& pose);

// Vicon's world (Z up, millimetres, +Y forward) and BVH's (Y up, centimetres, +Z forward) are
// one proper rotation apart: (x, y, z)_bvh = (-x, z, y)_vicon.
Vec3 ViconToBvhPosition(const Vec3& mm);
Vec3 BvhToViconPosition(const Vec3& cm);
Mat3 ViconToBvhRotation(const Mat3& r);
Mat3 BvhToViconRotation(const Mat3& r);

}  // namespace duet::motion
