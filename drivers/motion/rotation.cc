#include "duet/motion/rotation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace duet::motion {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double Wrap(double a, double near) {
  while (a - near > 180.0) a -= 360.0;
  while (a - near < -180.0) a += 360.0;
  return a;
}

}  // namespace

Mat3 operator*(const Mat3& a, const Mat3& b) {
  Mat3 c;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      c(i, j) = a(i, 0) * b(0, j) + a(i, 1) * b(1, j) + a(i, 2) * b(2, j);
    }
  }
  return c;
}

Vec3 operator*(const Mat3& a, const Vec3& v) {
  return {a(0, 0) * v[0] + a(0, 1) * v[1] + a(0, 2) * v[2],
          a(1, 0) * v[0] + a(1, 1) * v[1] + a(1, 2) * v[2],
          a(2, 0) * v[0] + a(2, 1) * v[1] + a(2, 2) * v[2]};
}

Vec3 operator+(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 operator-(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

Mat3 Transpose(const Mat3& a) {
  Mat3 t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) t(i, j) = a(j, i);
  }
  return t;
}

Mat3 AxisRotation(int axis, double degrees) {
  const double c = std::cos(degrees * kDeg), s = std::sin(degrees * kDeg);
  Mat3 r;
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;
  r(i, i) = c;
  r(i, j) = -s;
  r(j, i) = s;
  r(j, j) = c;
  return r;
}

Mat3 EulerToMatrix(const std::array<int, 3>& axes, const Vec3& degrees) {
  return AxisRotation(axes[0], degrees[0]) * AxisRotation(axes[1], degrees[1]) *
         AxisRotation(axes[2], degrees[2]);
}

Vec3 MatrixToEuler(const std::array<int, 3>& axes, const Mat3& r, const Vec3* near) {
  // For R = R_i(a) R_j(b) R_k(c) with (i, j, k) a permutation: sign is +1 for cyclic orders.
  const int i = axes[0], j = axes[1], k = axes[2];
  const double sign = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const double sb = std::clamp(sign * r(i, k), -1.0, 1.0);
  double a, b, c;
  b = std::asin(sb);
  if (std::abs(sb) < 1.0 - 1e-12) {
    a = std::atan2(-sign * r(j, k), r(k, k));
    c = std::atan2(-sign * r(i, j), r(i, i));
  } else {
    // Gimbal lock: only a + c (or a - c) is defined; put it all in a.
    a = std::atan2(sign * r(k, j), r(j, j));
    c = 0;
  }
  Vec3 out{a / kDeg, b / kDeg, c / kDeg};
  if (near != nullptr) {
    out[0] = Wrap(out[0], (*near)[0]);
    out[2] = Wrap(out[2], (*near)[2]);
  }
  return out;
}

Mat3 ExpMap(const Vec3& w) {
  const double theta = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  Mat3 k;
  k.m = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0};
  double a, b;  // sin(t)/t, (1-cos(t))/t^2 with series near 0
  if (theta < 1e-8) {
    a = 1 - theta * theta / 6;
    b = 0.5 - theta * theta / 24;
  } else {
    a = std::sin(theta) / theta;
    b = (1 - std::cos(theta)) / (theta * theta);
  }
  const Mat3 k2 = k * k;
  Mat3 r;
  for (size_t n = 0; n < 9; ++n) r.m[n] = (n % 4 == 0 ? 1.0 : 0.0) + a * k.m[n] + b * k2.m[n];
  return r;
}

Vec3 LogMap(const Mat3& r) {
  const double tr = r(0, 0) + r(1, 1) + r(2, 2);
  const double cos_t = std::clamp((tr - 1) / 2, -1.0, 1.0);
  const double theta = std::acos(cos_t);
  const Vec3 v{r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)};
  if (theta < 1e-6) return {v[0] / 2, v[1] / 2, v[2] / 2};  // sin(t) ~ t
  if (std::numbers::pi - theta < 1e-4) {
    // Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
    int d = 0;
    if (r(1, 1) > r(d, d)) d = 1;
    if (r(2, 2) > r(d, d)) d = 2;
    Vec3 axis;
    const double s = std::sqrt(std::max(0.0, (r(d, d) - cos_t) / (1 - cos_t)));
    for (int e = 0; e < 3; ++e) {
      axis[static_cast<size_t>(e)] = e == d ? s : (r(d, e) + r(e, d)) / (2 * (1 - cos_t) * s);
    }
    // Fix the sign with the (small) antisymmetric part.
    if (axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2] < 0) axis = {-axis[0], -axis[1], -axis[2]};
    return {axis[0] * theta, axis[1] * theta, axis[2] * theta};
  }
  const double f = theta / (2 * std::sin(theta));
  return {v[0] * f, v[1] * f, v[2] * f};
}

}  // namespace duet::motion
