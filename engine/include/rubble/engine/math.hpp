// Small rotation helpers used in hot loops (inline, allocation-free).
#pragma once

#include <cmath>

#include "rubble/engine/types.hpp"

namespace rubble {

// Quaternion of the rotation vector `phi` (axis * angle), exact for all angles.
inline Quat QuatFromRotationVector(const Vec3& phi) {
  const double a2 = phi.squaredNorm();
  double c, s;  // cos(a/2), sin(a/2)/a
  if (a2 < 1e-4) {
    // Series to a^4 (the per-step case): truncation error < a^6 / 46080 < 3e-17.
    c = 1.0 - a2 * (1.0 / 8.0 - a2 / 384.0);
    s = 0.5 - a2 * (1.0 / 48.0 - a2 / 3840.0);
  } else {
    const double a = std::sqrt(a2);
    c = std::cos(0.5 * a);
    s = std::sin(0.5 * a) / a;
  }
  return Quat(c, s * phi.x(), s * phi.y(), s * phi.z());
}

// Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion.
inline Vec3 RotationVectorFromQuat(const Quat& q) {
  const double sign = q.w() < 0.0 ? -1.0 : 1.0;
  const Vec3 v(sign * q.x(), sign * q.y(), sign * q.z());
  const double w = sign * q.w();
  const double s2 = v.squaredNorm();
  if (s2 < 2.5e-3) {
    // 2 asin(s)/s with s = |v| (w = sqrt(1 - s^2) >= 0.9987): series to s^8, error < 1e-13.
    const double f = 2.0 * (1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (5.0 / 112.0 +
                                                                          s2 * 35.0 / 1152.0))));
    return f * v;
  }
  const double s = std::sqrt(s2);
  return (2.0 * std::atan2(s, w) / s) * v;
}

// Second column of the rotation matrix of unit quaternion q: R(q) * (0, 1, 0).
inline Vec3 QuatAxisY(const Quat& q) {
  const double x = q.x(), y = q.y(), z = q.z(), w = q.w();
  return Vec3(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x));
}

}  // namespace rubble
