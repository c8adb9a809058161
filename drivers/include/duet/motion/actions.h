#pragma once
// Per-frame action labels of the seed paper (SIT / WALK / STAND) from a skeleton's hips: hip
// height below 60 cm is SIT, a horizontal hip speed above 0.35 m/s (measured over +-0.25 s) is
// WALK, anything else STAND. Units are the studio's: centimetres, Y up.

#include <optional>
#include <string_view>
#include <vector>

#include "duet/motion/rotation.h"

namespace duet::motion {

inline constexpr double kSitHipHeightCm = 60;
inline constexpr double kWalkSpeedMps = 0.35;

// The one-hot order the generator uses.
enum class Action { kStand = 0, kSit = 1, kWalk = 2 };
inline constexpr int kActionCount = 3;

const char* ActionName(Action a);
std::optional<Action> ParseAction(std::string_view name);  // "SIT", "WALK", "STAND"

// `hips_cm` per frame at `fps`.
std::vector<Action> LabelActions(const std::vector<Vec3>& hips_cm, double fps);

}  // namespace duet::motion
