// The hot-loop rotation helpers of math.hpp against Eigen's reference operations, over the
// whole range of angles (the element kernel only meets small ones in a standing frame, but
// every angle in a collapse) and every branch of Shepperd's method.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "rubble/engine/math.hpp"

namespace rubble {
namespace {

constexpr double kRoundOff = 4e-15;   // a few ulps of O(1) quantities
constexpr double kSeriesTol = 1e-13;  // truncation of the small-angle series

Quat RandomRotation(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> u(-1, 1);
  Vec3 axis(u(rng), u(rng), u(rng));
  axis.normalize();
  const double angle = max_angle * std::abs(u(rng));
  return Quat(Eigen::AngleAxisd(angle, axis));
}

TEST(RotationMath, ProductsMatchEigen) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 200; ++trial) {
    const Quat a = RandomRotation(rng, kPi), b = RandomRotation(rng, kPi);
    EXPECT_LT((QuatMul(a, b).coeffs() - (a * b).coeffs()).norm(), kRoundOff);
    EXPECT_LT((QuatConjMul(a, b).coeffs() - (a.conjugate() * b).coeffs()).norm(), kRoundOff);
  }
}

// Angles from 1e-9 to pi, with many near the switch to the series (sin(a/2)^2 = 2.5e-3).
TEST(RotationMath, RotationVectorInvertsExponentialAtAllAngles) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  const double switch_angle = 2.0 * std::asin(std::sqrt(2.5e-3));
  for (int trial = 0; trial < 2000; ++trial) {
    Vec3 axis(u(rng), u(rng), u(rng));
    axis.normalize();
    double angle;
    if (trial % 3 == 0) {
      angle = switch_angle * (1.0 + 0.01 * u(rng));
    } else if (trial % 3 == 1) {
      angle = std::pow(10.0, -9.0 + 9.0 * std::abs(u(rng))) * 3.0;
    } else {
      angle = (kPi - 1e-6) * std::abs(u(rng));
    }
    const Vec3 phi = angle * axis;
    const Quat q = QuatFromRotationVector(phi);
    const Vec3 back = RotationVectorFromQuat(q);
    EXPECT_LT((back - phi).norm(), kSeriesTol * std::max(1.0, angle)) << "angle " << angle;
    // -q is the same rotation.
    const Vec3 back_neg = RotationVectorFromQuat(Quat(-q.coeffs()));
    EXPECT_LT((back_neg - phi).norm(), kSeriesTol * std::max(1.0, angle)) << "angle " << angle;
    // A scaled quaternion with its squared norm known gives the same vector.
    const double scale = 0.1 + 10.0 * std::abs(u(rng));
    const Vec3 scaled =
        RotationVectorFromScaledQuat(Quat(scale * q.coeffs()), 1.0 / (scale * scale));
    EXPECT_LT((scaled - phi).norm(), kSeriesTol * std::max(1.0, angle)) << "angle " << angle;
    // The reference: Eigen's angle-axis of q.
    const Eigen::AngleAxisd ref(q);
    const Vec3 ref_phi = ref.angle() <= kPi ? Vec3(ref.angle() * ref.axis())
                                            : Vec3((ref.angle() - 2 * kPi) * ref.axis());
    EXPECT_LT((back - ref_phi).norm(), kSeriesTol * std::max(1.0, angle)) << "angle " << angle;
  }
}

// Frames [c0 c1 c2] = s R for rotations that pick each of Shepperd's four pivots.
TEST(RotationMath, ScaledFrameQuatIsTheFrameRotationInEveryBranch) {
  std::mt19937 rng(3);
  int branch_count[4] = {0, 0, 0, 0};
  for (int trial = 0; trial < 4000; ++trial) {
    const Quat q = RandomRotation(rng, kPi);
    const Mat3 r = q.toRotationMatrix();
    const double s = 0.01 + 3.0 * (trial % 7);
    double n2 = 0;
    const Quat scaled = ScaledFrameQuat(s * r.col(0), s * r.col(1), s * r.col(2), s, n2);
    EXPECT_NEAR(scaled.squaredNorm(), n2, 1e-13 * n2) << "trial " << trial;
    const Quat unit(scaled.coeffs() / std::sqrt(n2));
    const double sign = unit.coeffs().dot(q.coeffs()) < 0 ? -1.0 : 1.0;
    EXPECT_LT((sign * unit.coeffs() - q.coeffs()).norm(), kRoundOff) << "trial " << trial;
    const double tr = r.trace();
    const int branch = tr > 0                                      ? 0
                       : (r(1, 1) > r(0, 0) && r(1, 1) >= r(2, 2)) ? 1
                       : (r(2, 2) > r(0, 0) && r(2, 2) > r(1, 1))  ? 2
                                                                   : 3;
    ++branch_count[branch];
  }
  for (int b = 0; b < 4; ++b) EXPECT_GT(branch_count[b], 100) << "branch " << b;
}

TEST(RotationMath, RenormalizedMatchesNormalized) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 1000; ++trial) {
    const Quat q = RandomRotation(rng, kPi);
    // Near-unit input (products of unit quaternions): the Newton step.
    const Quat near(q.coeffs() * (1.0 + 1e-9 * u(rng)));
    EXPECT_LT((QuatRenormalized(near).coeffs() - near.normalized().coeffs()).norm(), 5e-16);
    EXPECT_LT(std::abs(QuatRenormalized(near).squaredNorm() - 1.0), 1e-15);
    // Any other input: the exact path.
    const Quat far(q.coeffs() * (2.0 + u(rng)));
    EXPECT_LT((QuatRenormalized(far).coeffs() - far.normalized().coeffs()).norm(), kRoundOff);
  }
}

}  // namespace
}  // namespace rubble
