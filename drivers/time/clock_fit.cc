#include "duet/time/clock_fit.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace duet {
namespace {

struct P {
  double x;
  double y;
};

double Cross(const P& o, const P& a, const P& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Least-squares line through `pts` read at x = `mx` (their mean x). False when every x is equal.
bool LeastSquares(const std::vector<P>& pts, double mx, double* slope, double* y_at_mx) {
  double my = 0;
  for (const P& p : pts) my += p.y;
  my /= static_cast<double>(pts.size());
  double sxx = 0, sxy = 0;
  for (const P& p : pts) {
    sxx += (p.x - mx) * (p.x - mx);
    sxy += (p.x - mx) * (p.y - my);
  }
  if (sxx == 0) return false;
  *slope = sxy / sxx;
  *y_at_mx = my;
  return true;
}

}  // namespace

std::optional<LinearMap> FitLine(const std::deque<std::pair<int64_t, int64_t>>& points,
                                 FitMethod method, FitQuality* quality) {
  if (points.size() < 2) return std::nullopt;
  // Centre both axes on the first point so doubles keep sub-ns precision over hours.
  const int64_t bx = points.front().first;
  const int64_t by = points.front().second;
  std::vector<P> pts;
  pts.reserve(points.size());
  double mx = 0;
  for (const auto& [x, y] : points) {
    pts.push_back({static_cast<double>(x - bx), static_cast<double>(y - by)});
    mx += pts.back().x;
  }
  if (!std::is_sorted(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.x < b.x; })) {
    std::sort(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.x < b.x; });
  }
  if (pts.back().x == pts.front().x) return std::nullopt;
  mx /= static_cast<double>(pts.size());

  double slope = 0;
  double y_at_mx = 0;
  std::vector<P> kept;           // the robust fit's inliers
  const std::vector<P>* used = &pts;  // the points the quality is measured on
  if (method == FitMethod::kLeastSquares) {
    if (!LeastSquares(pts, mx, &slope, &y_at_mx)) return std::nullopt;
  } else if (method == FitMethod::kRobust) {
    if (!LeastSquares(pts, mx, &slope, &y_at_mx)) return std::nullopt;
    // Twice: drop what lies beyond 3.5 robust sigmas (1.4826 MAD) of the line, refit the rest.
    std::vector<double> abs_res(pts.size());
    for (int round = 0; round < 2; ++round) {
      for (size_t i = 0; i < pts.size(); ++i) {
        abs_res[i] = std::abs(pts[i].y - (y_at_mx + slope * (pts[i].x - mx)));
      }
      std::vector<double> sorted = abs_res;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      const double sigma = 1.4826 * sorted[sorted.size() / 2];
      const double limit = std::max(3.5 * sigma, 1.0);
      std::vector<P> inliers;
      for (size_t i = 0; i < pts.size(); ++i) {
        if (abs_res[i] <= limit) inliers.push_back(pts[i]);
      }
      if (inliers.size() < 2 || inliers.size() == used->size()) break;
      double kmx = 0;
      for (const P& p : inliers) kmx += p.x;
      kmx /= static_cast<double>(inliers.size());
      double s = 0, y = 0;
      if (!LeastSquares(inliers, kmx, &s, &y)) break;
      slope = s;
      y_at_mx = y + s * (mx - kmx);  // the same line, read at the window's mean x
      kept = std::move(inliers);
      used = &kept;
    }
  } else {
    // Lower convex hull (Andrew's monotone chain), then the edge that spans the mean x.
    std::vector<P> hull;
    for (const P& p : pts) {
      if (!hull.empty() && hull.back().x == p.x) {
        if (p.y >= hull.back().y) continue;
        hull.pop_back();
      }
      while (hull.size() >= 2 && Cross(hull[hull.size() - 2], hull.back(), p) <= 0) {
        hull.pop_back();
      }
      hull.push_back(p);
    }
    size_t i = 0;
    while (i + 2 < hull.size() && hull[i + 1].x < mx) ++i;
    const P& a = hull[i];
    const P& b = hull[i + 1];
    slope = (b.y - a.y) / (b.x - a.x);
    y_at_mx = a.y + slope * (mx - a.x);
  }

  LinearMap map;
  map.x0 = static_cast<double>(bx) + mx;
  map.y0 = static_cast<double>(by) + y_at_mx;
  map.slope = slope;
  if (quality != nullptr) {
    double sum2 = 0, worst = 0;
    for (const P& p : *used) {
      const double r = p.y - (y_at_mx + slope * (p.x - mx));
      sum2 += r * r;
      worst = std::max(worst, std::abs(r));
    }
    quality->points = static_cast<int64_t>(used->size());
    quality->trimmed = static_cast<int64_t>(pts.size() - used->size());
    quality->residual_rms = std::sqrt(sum2 / static_cast<double>(used->size()));
    quality->residual_max = worst;
  }
  return map;
}

ClockFit::ClockFit(size_t max_points, int refit_every, FitMethod method)
    : max_points_(std::max<size_t>(max_points, 2)),
      refit_every_(std::max(refit_every, 1)),
      method_(method) {}

void ClockFit::Add(int64_t x, int64_t y) {
  points_.emplace_back(x, y);
  if (points_.size() > max_points_) points_.pop_front();
  if (++since_refit_ >= refit_every_ || !map_.has_value()) Refit();
}

void ClockFit::Refit() {
  since_refit_ = 0;
  FitQuality q;
  if (auto m = FitLine(points_, method_, &q)) {
    map_ = *m;
    quality_ = q;
  }
}

}  // namespace duet
