// Where the actors start: plain maths on the skeleton, outside the LibTorch module so that the
// daemon's preview jobs can place actors without loading it.

#include <numbers>

#include "generator/generator.h"
#include "generator/motion/bvh.h"
#include "generator/motion/representation.h"

namespace duet::gen {

std::array<Placement, 2> DefaultPlacement() {
  return {Placement{-100, 0, std::numbers::pi / 2}, Placement{100, 0, -std::numbers::pi / 2}};
}

Placement PlacementFromFrame(const motion::Skeleton& s, const std::vector<double>& frame) {
  const motion::Pose p = motion::PoseFromFrame(s, frame);
  return {p.translation[0][0], p.translation[0][2], motion::HeadingYaw(p.rotation[0])};
}

}  // namespace duet::gen
