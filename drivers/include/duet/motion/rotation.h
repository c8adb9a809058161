#pragma once
// Small fixed-size rotation maths for skeletons: 3-vectors, 3x3 rotation matrices, Euler
// angles in any of the six Tait-Bryan orders, exponential maps. Doubles throughout.

#include <array>
#include <string>

namespace duet::motion {

using Vec3 = std::array<double, 3>;

struct Mat3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major
  static Mat3 Identity() { return {}; }
  double operator()(int r, int c) const { return m[static_cast<size_t>(r * 3 + c)]; }
  double& operator()(int r, int c) { return m[static_cast<size_t>(r * 3 + c)]; }
};

Mat3 operator*(const Mat3& a, const Mat3& b);
Vec3 operator*(const Mat3& a, const Vec3& v);
Vec3 operator+(const Vec3& a, const Vec3& b);
Vec3 operator-(const Vec3& a, const Vec3& b);
Mat3 Transpose(const Mat3& a);

// Rotation by `degrees` about axis 0 (x), 1 (y) or 2 (z).
Mat3 AxisRotation(int axis, double degrees);
// R = R_{axes[0]}(angles[0]) * R_{axes[1]}(angles[1]) * R_{axes[2]}(angles[2]): the BVH
// convention, where rotation channels apply in the order they are listed.
Mat3 EulerToMatrix(const std::array<int, 3>& axes, const Vec3& degrees);
// The inverse for distinct axes, with the middle angle in [-90, 90]; `near` (degrees) picks,
// per angle, the 360-degree wrap closest to it (continuity with a previous frame).
Vec3 MatrixToEuler(const std::array<int, 3>& axes, const Mat3& r, const Vec3* near = nullptr);

// Exponential map (axis * angle in radians) <-> rotation matrix (Rodrigues); Log returns an
// angle in [0, pi].
Mat3 ExpMap(const Vec3& w);
Vec3 LogMap(const Mat3& r);

}  // namespace duet::motion
