#pragma once
// Fitted linear maps between two time axes (a device's native counter and monotonic ns, or
// monotonic ns and house frames). Pure maths, no I/O, no clock reads.
//
// Jitter on a capture path is a non-negative delivery latency: a timestamp is never earlier
// than the event. The fit is therefore the lower support line of the points: among lines that
// lie on or below every point it takes the one closest to them on average, which is the edge of
// the lower convex hull spanning the mean x. With latency noise it recovers the zero-latency
// line; least squares would be biased by the mean latency. For timestamps a device stamps itself
// (symmetric jitter around the event, with outliers) the robust fit is unbiased: least squares,
// then the points beyond 3.5 robust standard deviations (from the median absolute residual) are
// dropped and the rest refitted, twice.

#include <cstdint>
#include <deque>
#include <optional>
#include <utility>

namespace duet {

// y = intercept + slope * (x - x0), in doubles centred at x0 for precision.
struct LinearMap {
  double x0 = 0;
  double y0 = 0;  // y at x0
  double slope = 1;
  double Map(double x) const { return y0 + slope * (x - x0); }
  double Inverse(double y) const { return x0 + (y - y0) / slope; }
};

enum class FitMethod { kLowerEnvelope = 1, kLeastSquares = 2, kRobust = 3 };

struct FitQuality {
  int64_t points = 0;       // the points the line rests on
  int64_t trimmed = 0;      // robust fit: points of the window it left out
  double residual_rms = 0;  // of y about the line, in y units, over `points`
  double residual_max = 0;
};

// Fits over all points passed. Needs >= 2 points with distinct x; nullopt otherwise.
std::optional<LinearMap> FitLine(const std::deque<std::pair<int64_t, int64_t>>& points,
                                 FitMethod method, FitQuality* quality = nullptr);

// A sliding window of (x, y) observations with a continuously refreshed fit. Not thread-safe:
// the owner serialises access.
class ClockFit {
 public:
  // Keeps at most `max_points`; a refit runs every `refit_every` additions.
  explicit ClockFit(size_t max_points = 4096, int refit_every = 16,
                    FitMethod method = FitMethod::kLowerEnvelope);

  void Add(int64_t x, int64_t y);
  // Forces a refit of the current window (also used after the last Add of a test).
  void Refit();
  bool valid() const { return map_.has_value(); }
  const std::optional<LinearMap>& map() const { return map_; }
  const FitQuality& quality() const { return quality_; }
  size_t size() const { return points_.size(); }
  const std::deque<std::pair<int64_t, int64_t>>& points() const { return points_; }

 private:
  size_t max_points_;
  int refit_every_;
  FitMethod method_;
  int since_refit_ = 0;
  std::deque<std::pair<int64_t, int64_t>> points_;
  std::optional<LinearMap> map_;
  FitQuality quality_;
};

}  // namespace duet
