#include "generator/torch/metrics.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "generator/torch/common.h"

namespace duet::gen::metrics {
namespace {

torch::Tensor ToDouble(const Rows& rows) {
  if (rows.empty()) return torch::zeros({0, 0}, torch::kDouble);
  torch::Tensor t = torch::empty({static_cast<int64_t>(rows.size()), static_cast<int64_t>(rows[0].size())}, torch::kDouble);
  double* p = t.data_ptr<double>();
  for (const auto& r : rows) p = std::copy(r.begin(), r.end(), p);
  return t;
}

double Distance(const std::vector<double>& x, const std::vector<double>& y) {
  double d = 0;
  for (size_t k = 0; k < x.size() && k < y.size(); ++k) d += (x[k] - y[k]) * (x[k] - y[k]);
  return std::sqrt(d);
}

// A moving average over `width` frames, [t - width / 2, t - width / 2 + width), truncated at the
// ends: a width of one period nulls that frequency.
std::vector<double> Box(const std::vector<double>& x, int width) {
  std::vector<double> out(x.size());
  for (size_t t = 0; t < x.size(); ++t) {
    const int64_t a = std::max<int64_t>(0, static_cast<int64_t>(t) - width / 2);
    const int64_t b = std::min<int64_t>(static_cast<int64_t>(x.size()), static_cast<int64_t>(t) - width / 2 + width);
    double sum = 0;
    for (int64_t k = a; k < b; ++k) sum += x[static_cast<size_t>(k)];
    out[t] = sum / static_cast<double>(b - a);
  }
  return out;
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::min(a.size(), b.size());
  if (n < 2) return 0;
  double ma = 0, mb = 0;
  for (size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= static_cast<double>(n);
  mb /= static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0;
}

}  // namespace

double Frechet(const Rows& a_rows, const Rows& b_rows) {
  const torch::Tensor a = ToDouble(a_rows), b = ToDouble(b_rows);
  if (a.size(0) == 0 || b.size(0) == 0) return 0;
  auto stats = [](const torch::Tensor& x, torch::Tensor* mu, torch::Tensor* cov) {
    *mu = x.mean(0);
    const torch::Tensor c = x - *mu;
    *cov = torch::matmul(c.t(), c) / std::max<int64_t>(1, x.size(0) - 1);
  };
  auto sqrtm = [](const torch::Tensor& m) {
    auto [w, v] = torch::linalg::eigh((m + m.t()) / 2, "L");
    return torch::matmul(v * w.clamp_min(0).sqrt().unsqueeze(0), v.t());
  };
  torch::Tensor m1, c1, m2, c2;
  stats(a, &m1, &c1);
  stats(b, &m2, &c2);
  const torch::Tensor s1 = sqrtm(c1);
  const torch::Tensor cross = sqrtm(torch::matmul(torch::matmul(s1, c2), s1));
  return std::max(0.0, ((m1 - m2).pow(2).sum() + c1.trace() + c2.trace() - 2 * cross.trace()).item<double>());
}

double Diversity(const Rows& rows, int pairs, uint64_t seed) {
  if (rows.size() < 2 || pairs < 1) return 0;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, rows.size() - 1);
  double sum = 0;
  for (int i = 0; i < pairs; ++i) sum += Distance(rows[pick(rng)], rows[pick(rng)]);
  return sum / pairs;
}

double PerInputDiversity(const std::vector<std::vector<Rows>>& samples) {
  double sum = 0;
  int inputs = 0;
  for (const auto& per_input : samples) {
    if (per_input.size() < 2) continue;
    double d = 0;
    int64_t n = 0;
    for (size_t i = 0; i < per_input.size(); ++i) {
      for (size_t j = i + 1; j < per_input.size(); ++j) {
        for (size_t t = 0; t < per_input[i].size() && t < per_input[j].size(); ++t) {
          d += Distance(per_input[i][t], per_input[j][t]);
          ++n;
        }
      }
    }
    if (n == 0) continue;
    sum += d / static_cast<double>(n);
    ++inputs;
  }
  return inputs > 0 ? sum / inputs : 0;
}

double SmoothedPearson(const std::vector<double>& a, const std::vector<double>& b, int half) {
  return Pearson(Box(a, 2 * half + 1), Box(b, 2 * half + 1));  // centred: [t - half, t + half]
}

double FootSkate(const std::vector<std::vector<motion::Vec3>>& feet, double fps) {
  const size_t n = feet.size();
  if (n < 2 || feet[0].empty()) return 0;
  double floor = 1e18;
  for (const auto& f : feet) {
    for (const auto& p : f) floor = std::min(floor, p[1]);
  }
  int skating = 0;
  for (size_t t = 0; t + 1 < n; ++t) {
    bool any = false;
    for (size_t j = 0; j < feet[t].size(); ++j) {
      auto speed = [&](size_t u) {  // m/s over the ground
        return std::hypot(feet[u + 1][j][0] - feet[u][j][0], feet[u + 1][j][2] - feet[u][j][2]) * fps / 100;
      };
      const bool contact = feet[t][j][1] - floor < 5 && feet[t + 1][j][1] - floor < 5;
      double avg = 0;
      int k = 0;
      for (size_t u = t >= 2 ? t - 2 : 0; u <= t + 2 && u + 1 < n; ++u, ++k) avg += speed(u);
      avg /= std::max(1, k);
      if (contact && speed(t) > 0.5 && avg > 0.5) any = true;
    }
    skating += any ? 1 : 0;
  }
  return static_cast<double>(skating) / static_cast<double>(n - 1);
}

double GroundTravelPerMinute(const std::vector<motion::Vec3>& hips, double fps) {
  if (hips.size() < 2) return 0;
  std::vector<double> x, z;
  for (const auto& h : hips) {
    x.push_back(h[0]);
    z.push_back(h[2]);
  }
  const int width = static_cast<int>(std::lround(fps));
  const std::vector<double> sx = Box(Box(x, width), width), sz = Box(Box(z, width), width);
  double path = 0;
  for (size_t t = 1; t < hips.size(); ++t) path += std::hypot(sx[t] - sx[t - 1], sz[t] - sz[t - 1]);
  const double minutes = static_cast<double>(hips.size() - 1) / fps / 60;
  return path / 100 / minutes;
}

double ActionAgreement(const std::vector<motion::Vec3>& hips, const std::vector<motion::Action>& labels, double fps) {
  const std::vector<motion::Action> read = motion::LabelActions(hips, fps);
  const size_t n = std::min(read.size(), labels.size());
  if (n == 0) return 0;
  size_t same = 0;
  for (size_t t = 0; t < n; ++t) same += read[t] == labels[t] ? 1 : 0;
  return static_cast<double>(same) / static_cast<double>(n);
}

double StandDrift(const std::vector<motion::Vec3>& hips, const std::vector<bool>& standing, double fps) {
  double sum = 0;
  int stretches = 0;
  const size_t n = std::min(hips.size(), standing.size());
  for (size_t t = 0; t < n;) {
    if (!standing[t]) {
      ++t;
      continue;
    }
    size_t end = t;
    double worst = 0;
    while (end < n && standing[end]) {
      worst = std::max(worst, std::hypot(hips[end][0] - hips[t][0], hips[end][2] - hips[t][2]));
      ++end;
    }
    if (static_cast<double>(end - t) >= fps) {
      sum += worst / 100;
      ++stretches;
    }
    t = end;
  }
  return stretches > 0 ? sum / stretches : 0;
}

double HipHeightError(const std::vector<motion::Vec3>& hips, const std::vector<motion::Vec3>& truth) {
  const size_t n = std::min(hips.size(), truth.size());
  if (n == 0) return 0;
  double sum = 0;
  for (size_t t = 0; t < n; ++t) sum += std::abs(hips[t][1] - truth[t][1]);
  return sum / static_cast<double>(n);
}

double StandHipDeviation(const std::vector<motion::Vec3>& hips, const std::vector<bool>& standing, double standing_height) {
  double worst = 0;
  for (size_t t = 0; t < hips.size() && t < standing.size(); ++t) {
    if (standing[t]) worst = std::max(worst, std::abs(hips[t][1] - standing_height));
  }
  return worst;
}

double BlinksPerMinute(const std::vector<double>& w, double fps) {
  if (w.size() < 2) return 0;
  int blinks = 0;
  bool open = true;
  for (double v : w) {
    if (open && v > 0.5) {
      ++blinks;
      open = false;
    } else if (!open && v < 0.3) {
      open = true;
    }
  }
  return blinks / (static_cast<double>(w.size()) / fps / 60);
}

}  // namespace duet::gen::metrics
