#include "generator/motion/constraints.h"

#include <algorithm>
#include <cmath>

namespace duet::motion {

void ConstrainToActions(const Skeleton& s, std::vector<std::vector<double>>* frames, const std::vector<Action>& actions,
                        double standing_height, const ActionConstraints& c) {
  if (s.joints.empty() || frames->empty()) return;
  const Joint& root = s.joints[0];
  const int cx = root.position_channel[0], cy = root.position_channel[1], cz = root.position_channel[2];
  if (cx < 0 || cy < 0 || cz < 0) return;
  const auto ix = static_cast<size_t>(root.first_channel + cx), iy = static_cast<size_t>(root.first_channel + cy),
             iz = static_cast<size_t>(root.first_channel + cz);
  auto standing = [&](size_t t) { return t >= actions.size() || actions[t] == Action::kStand; };
  if (standing_height <= 0) {
    std::vector<double> h;
    for (size_t t = 0; t < frames->size(); ++t) {
      if (standing(t)) h.push_back((*frames)[t][iy]);
    }
    if (h.empty()) return;
    std::nth_element(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(h.size() / 2), h.end());
    standing_height = h[h.size() / 2];
  }
  // The sampled ground path, as steps; the constrained one integrates them with a leak back to
  // the stretch's start while standing.
  double x = (*frames)[0][ix], z = (*frames)[0][iz], sx = x, sz = z;
  double px = x, pz = z;  // the sampled position of the previous frame
  for (size_t t = 0; t < frames->size(); ++t) {
    std::vector<double>& f = (*frames)[t];
    const double dx = f[ix] - px, dz = f[iz] - pz;
    px = f[ix];
    pz = f[iz];
    if (t > 0) {
      const double step = std::hypot(dx, dz);
      const double k = standing(t) && c.max_step_cm > 0 && step > c.max_step_cm ? c.max_step_cm / step : 1;
      x += k * dx;
      z += k * dz;
    }
    if (standing(t)) {
      if (t > 0 && !standing(t - 1)) {
        sx = x;
        sz = z;
      }
      x -= c.return_per_frame * (x - sx);
      z -= c.return_per_frame * (z - sz);
      const double d = f[iy] - standing_height;
      f[iy] = standing_height + c.hip_band_cm * std::tanh(d / c.hip_band_cm);
    }
    f[ix] = x;
    f[iz] = z;
  }
}

}  // namespace duet::motion
