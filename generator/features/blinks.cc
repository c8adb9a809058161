#include "generator/features/blinks.h"

#include <algorithm>
#include <numeric>

#include "absl/strings/str_cat.h"

namespace duet::features {
namespace {

constexpr int kBefore = 4;  // frames of the shape before the rise through 0.5
constexpr int kAfter = 10;  // and after it: a long blink of a third of a second fits at 30 fps

}  // namespace

double BlinkModel::per_minute() const {
  if (intervals_s.empty()) return 0;
  const double mean = std::accumulate(intervals_s.begin(), intervals_s.end(), 0.0) / static_cast<double>(intervals_s.size());
  return mean > 0 ? 60 / mean : 0;
}

nlohmann::json BlinkModel::ToJson() const {
  return {{"fps", fps}, {"intervals_s", intervals_s}, {"shape", shape}, {"onset", onset}, {"open_ceiling", open_ceiling}};
}

absl::StatusOr<BlinkModel> BlinkModel::FromJson(const nlohmann::json& j) {
  BlinkModel m;
  try {
    m.fps = j.at("fps").get<double>();
    m.intervals_s = j.at("intervals_s").get<std::vector<double>>();
    m.shape = j.at("shape").get<std::vector<float>>();
    m.onset = j.at("onset").get<int>();
    m.open_ceiling = j.at("open_ceiling").get<float>();
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("blink model: ", e.what()));
  }
  if (!(m.fps > 0) || m.onset < 0 || (!m.shape.empty() && m.onset >= static_cast<int>(m.shape.size()))) {
    return absl::InvalidArgumentError("blink model: fps, onset and shape do not fit together");
  }
  for (double v : m.intervals_s) {
    if (!(v > 0)) return absl::InvalidArgumentError("blink model: an interval that is not positive");
  }
  return m;
}

std::vector<int64_t> FindBlinks(const std::vector<float>& weights) {
  std::vector<int64_t> out;
  bool open = true;
  for (size_t t = 0; t < weights.size(); ++t) {
    if (open && weights[t] > 0.5f) {
      out.push_back(static_cast<int64_t>(t));
      open = false;
    } else if (!open && weights[t] < 0.3f) {
      open = true;
    }
  }
  return out;
}

BlinkModel FitBlinks(const std::vector<std::vector<float>>& tracks, double fps) {
  BlinkModel m;
  m.fps = fps;
  std::vector<double> sum(kBefore + 1 + kAfter, 0.0);
  int shapes = 0;
  std::vector<float> open;  // weights away from every blink
  for (const std::vector<float>& w : tracks) {
    const std::vector<int64_t> rises = FindBlinks(w);
    for (size_t i = 1; i < rises.size(); ++i) m.intervals_s.push_back(static_cast<double>(rises[i] - rises[i - 1]) / fps);
    std::vector<bool> near(w.size(), false);
    for (int64_t r : rises) {
      for (int64_t t = std::max<int64_t>(0, r - kBefore); t <= std::min<int64_t>(static_cast<int64_t>(w.size()) - 1, r + kAfter); ++t) {
        near[static_cast<size_t>(t)] = true;
      }
      if (r - kBefore < 0 || r + kAfter >= static_cast<int64_t>(w.size())) continue;  // cut by the track's ends
      for (int k = -kBefore; k <= kAfter; ++k) sum[static_cast<size_t>(k + kBefore)] += w[static_cast<size_t>(r + k)];
      ++shapes;
    }
    for (size_t t = 0; t < w.size(); ++t) {
      if (!near[t]) open.push_back(w[t]);
    }
  }
  if (m.intervals_s.empty() || shapes == 0) return BlinkModel{.fps = fps};
  for (double s : sum) m.shape.push_back(static_cast<float>(s / shapes));
  m.onset = kBefore;
  if (!open.empty()) {
    const size_t k = std::min(open.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(open.size())));
    std::nth_element(open.begin(), open.begin() + static_cast<std::ptrdiff_t>(k), open.end());
    m.open_ceiling = open[k];
  }
  return m;
}

std::vector<int64_t> DrawBlinkOnsets(const BlinkModel& m, int64_t frames, std::mt19937_64& rng) {
  std::vector<int64_t> out;
  if (m.empty()) return out;
  std::uniform_int_distribution<size_t> pick(0, m.intervals_s.size() - 1);
  std::uniform_real_distribution<double> part(0, 1);
  // The stationary start: the first onset a uniform part of an interval drawn in proportion to
  // its length (a long interval is the likelier one to be under way at frame 0).
  const double longest = *std::max_element(m.intervals_s.begin(), m.intervals_s.end());
  double first = 0;
  for (;;) {
    const double v = m.intervals_s[pick(rng)];
    if (part(rng) * longest <= v) {
      first = part(rng) * v;
      break;
    }
  }
  for (double t = first; t * m.fps < static_cast<double>(frames); t += m.intervals_s[pick(rng)]) {
    out.push_back(static_cast<int64_t>(t * m.fps));
  }
  return out;
}

std::vector<float> WithBlinks(const BlinkModel& m, const std::vector<float>& generated,
                              const std::vector<int64_t>& onsets) {
  std::vector<float> out(generated.size());
  for (size_t t = 0; t < generated.size(); ++t) out[t] = std::min(generated[t], m.open_ceiling);
  for (int64_t o : onsets) {
    for (size_t k = 0; k < m.shape.size(); ++k) {
      const int64_t t = o - m.onset + static_cast<int64_t>(k);
      if (t < 0 || t >= static_cast<int64_t>(out.size())) continue;
      out[static_cast<size_t>(t)] = std::max(out[static_cast<size_t>(t)], m.shape[k]);
    }
  }
  return out;
}

}  // namespace duet::features
