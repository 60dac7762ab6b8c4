// Small rotation helpers used in hot loops (inline, allocation-free).
//
// The element and integrator loops are bound by the latency of one long dependent chain per
// element or node (sqrt and division take ~15-20 cycles each), not by the number of
// operations: the helpers below keep sqrt and division off that chain where they can
// (unnormalised quaternions with a known norm, one Newton step for renormalisation) and sum
// products pairwise, which shortens the chain at no cost in accuracy (docs/PERFORMANCE.md).
#pragma once

#include <cmath>

#include "rubble/engine/types.hpp"

namespace rubble {

// Hamilton product a * b, summed pairwise (same value as Eigen's a * b up to round-off).
inline Quat QuatMul(const Quat& a, const Quat& b) {
  const double aw = a.w(), ax = a.x(), ay = a.y(), az = a.z();
  const double bw = b.w(), bx = b.x(), by = b.y(), bz = b.z();
  return Quat((aw * bw - ax * bx) - (ay * by + az * bz), (aw * bx + ax * bw) + (ay * bz - az * by),
              (aw * by - ax * bz) + (ay * bw + az * bx), (aw * bz + ax * by) - (ay * bx - az * bw));
}

// conj(a) * b without forming the conjugate (the rotation of b relative to a).
inline Quat QuatConjMul(const Quat& a, const Quat& b) {
  const double aw = a.w(), ax = a.x(), ay = a.y(), az = a.z();
  const double bw = b.w(), bx = b.x(), by = b.y(), bz = b.z();
  return Quat((aw * bw + ax * bx) + (ay * by + az * bz), (aw * bx - ax * bw) - (ay * bz - az * by),
              (aw * by - ay * bw) - (az * bx - ax * bz), (aw * bz - az * bw) - (ax * by - ay * bx));
}

// Quaternion of the rotation vector `phi` (axis * angle), exact for all angles.
// cos(a/2) and sin(a/2)/a from a2 = a^2 by their series to a^4, for a2 < kHalfAngleSeriesLimit
// (the per-step case): truncation error < a^6 / 46080 < 3e-17. A template on the lane type:
// double, or a SIMD pack of lanes (VerletKickDrift), the same operations in each.
inline constexpr double kHalfAngleSeriesLimit = 1e-4;
template <class L>
inline void HalfAngleSeries(L a2, L& c, L& s) {
  c = 1.0 - a2 * (1.0 / 8.0 - a2 / 384.0);
  s = 0.5 - a2 * (1.0 / 48.0 - a2 / 3840.0);
}

inline Quat QuatFromRotationVector(const Vec3& phi) {
  const double a2 = phi.squaredNorm();
  double c, s;  // cos(a/2), sin(a/2)/a
  if (a2 < kHalfAngleSeriesLimit) {
    HalfAngleSeries(a2, c, s);
  } else {
    const double a = std::sqrt(a2);
    c = std::cos(0.5 * a);
    s = std::sin(0.5 * a) / a;
  }
  return Quat(c, s * phi.x(), s * phi.y(), s * phi.z());
}

// q / |q| for a quaternion whose norm is 1 up to round-off (a product of unit quaternions), as
// Eigen's normalized() but without sqrt and division: one Newton step for 1/sqrt(n2) from 1,
// exact to 4e-17 while |n2 - 1| < 1e-8. Any other q takes the exact path.
// The Newton step's factor 1 / sqrt(n2) ~ 1.5 - n2 / 2, used while |n2 - 1| < kRenormalizeLimit
// (a template on the lane type, as HalfAngleSeries).
inline constexpr double kRenormalizeLimit = 1e-8;
template <class L>
inline L RenormalizeFactor(L n2) {
  return 1.5 - 0.5 * n2;
}

inline Quat QuatRenormalized(const Quat& q) {
  const double n2 = q.squaredNorm();
  double s;
  if (std::abs(n2 - 1.0) < kRenormalizeLimit) [[likely]] {
    s = RenormalizeFactor(n2);
  } else {
    s = 1.0 / std::sqrt(n2);
  }
  return Quat(s * q.w(), s * q.x(), s * q.y(), s * q.z());
}

// Rotation vector (axis * angle, angle in [0, pi]) of the rotation q / |q|, given
// inv_n2 = 1 / |q|^2 (to round-off). Callers that know |q| ahead of q itself save the
// normalisation's sqrt and division on the way to the result.
inline Vec3 RotationVectorFromScaledQuat(const Quat& q, double inv_n2) {
  const double x = q.x(), y = q.y(), z = q.z(), w = q.w();
  const double v2 = (x * x + y * y) + z * z;
  const double s2 = v2 * inv_n2;  // sin^2(angle / 2)
  double f;
  if (s2 < 2.5e-3) {
    // 2 asin(s)/s, s = sin(angle/2) (|w| / |q| >= 0.9987): series to s^8, error < 1e-13,
    // evaluated in Estrin's form (shorter dependency chain than Horner's).
    const double s4 = s2 * s2;
    const double lo = 2.0 + s2 * (1.0 / 3.0);
    const double hi = 3.0 / 20.0 + s2 * (5.0 / 56.0);
    f = (lo + s4 * (hi + s4 * (35.0 / 576.0))) * std::sqrt(inv_n2);
  } else {
    const double s = std::sqrt(v2);
    f = 2.0 * std::atan2(s, std::abs(w)) / s;
  }
  if (w < 0.0) f = -f;  // q and -q are the same rotation: take the angle in [0, pi]
  return Vec3(f * x, f * y, f * z);
}

// Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion.
inline Vec3 RotationVectorFromQuat(const Quat& q) { return RotationVectorFromScaledQuat(q, 1.0); }

// Quaternion of the rotation whose matrix has the columns c0 / s, c1 / s, c2 / s (s > 0; the
// columns orthogonal, each of length s, right-handed), scaled by an unknown positive factor:
// Shepperd's method on the largest of the trace and the diagonal, without its sqrt and
// division. Sets n2 = |result|^2 (= 4 s (s + pivot)), to round-off.
inline Quat ScaledFrameQuat(const Vec3& c0, const Vec3& c1, const Vec3& c2, double s, double& n2) {
  const double m00 = c0.x(), m10 = c0.y(), m20 = c0.z();
  const double m01 = c1.x(), m11 = c1.y(), m21 = c1.z();
  const double m02 = c2.x(), m12 = c2.y(), m22 = c2.z();
  const double tr = (m00 + m11) + m22;
  if (tr > 0.0) {
    const double t = s + tr;
    n2 = 4.0 * s * t;
    return Quat(t, m21 - m12, m02 - m20, m10 - m01);
  }
  if (m11 > m00 && m11 >= m22) {
    const double t = (s + m11) - (m22 + m00);
    n2 = 4.0 * s * t;
    return Quat(m02 - m20, m01 + m10, t, m21 + m12);
  }
  if (m22 > m00 && m22 > m11) {
    const double t = (s + m22) - (m00 + m11);
    n2 = 4.0 * s * t;
    return Quat(m10 - m01, m02 + m20, m12 + m21, t);
  }
  const double t = (s + m00) - (m11 + m22);
  n2 = 4.0 * s * t;
  return Quat(m21 - m12, t, m10 + m01, m20 + m02);
}

// Second column of the rotation matrix of unit quaternion q: R(q) * (0, 1, 0).
inline Vec3 QuatAxisY(const Quat& q) {
  const double x = q.x(), y = q.y(), z = q.z(), w = q.w();
  return Vec3(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x));
}

}  // namespace rubble
