// Where the actors start and what they are written on: plain maths on the skeleton, outside the
// LibTorch module so that the daemon's preview jobs can use it without loading the module.

#include <numbers>

#include "generator/generator.h"
#include "duet/motion/bvh.h"
#include "generator/motion/representation.h"

namespace duet::gen {

std::array<Placement, 2> DefaultPlacement() {
  return {Placement{-100, 0, std::numbers::pi / 2}, Placement{100, 0, -std::numbers::pi / 2}};
}

motion::Bvh SourceBvh(const GenerateResult& r, size_t actor) {
  motion::Bvh bvh;
  bvh.frame_time = 1.0 / 30;
  if (r.source[actor]) {
    bvh.skeleton = r.source[actor]->source();
    bvh.frames = r.source[actor]->ToSource(r.bvh[actor]);
  } else {
    bvh.skeleton = r.skeleton;
    bvh.frames = r.bvh[actor];
  }
  return bvh;
}

Placement PlacementFromFrame(const motion::Skeleton& s, const std::vector<double>& frame) {
  const motion::Pose p = motion::PoseFromFrame(s, frame);
  return {p.translation[0][0], p.translation[0][2], motion::HeadingYaw(p.rotation[0])};
}

}  // namespace duet::gen
