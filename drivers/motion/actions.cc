#include "duet/motion/actions.h"

#include <algorithm>
#include <cmath>

namespace duet::motion {

const char* ActionName(Action a) {
  switch (a) {
    case Action::kSit: return "SIT";
    case Action::kWalk: return "WALK";
    case Action::kStand: return "STAND";
  }
  return "STAND";
}

std::optional<Action> ParseAction(std::string_view name) {
  if (name == "SIT") return Action::kSit;
  if (name == "WALK") return Action::kWalk;
  if (name == "STAND") return Action::kStand;
  return std::nullopt;
}

std::vector<Action> LabelActions(const std::vector<Vec3>& hips, double fps) {
  const auto n = static_cast<int64_t>(hips.size());
  const int64_t half = std::max<int64_t>(1, std::llround(fps / 4));
  std::vector<Action> out;
  out.reserve(hips.size());
  for (int64_t k = 0; k < n; ++k) {
    const auto a = static_cast<size_t>(std::max<int64_t>(0, k - half));
    const auto b = static_cast<size_t>(std::min<int64_t>(n - 1, k + half));
    const double dt = static_cast<double>(b - a) / fps;
    const double speed = dt > 0 ? std::hypot(hips[b][0] - hips[a][0], hips[b][2] - hips[a][2]) / 100 / dt : 0;
    out.push_back(hips[static_cast<size_t>(k)][1] < kSitHipHeightCm ? Action::kSit
                  : speed > kWalkSpeedMps                          ? Action::kWalk
                                                                   : Action::kStand);
  }
  return out;
}

}  // namespace duet::motion
