// The beam element on its own: rigid-motion invariance, force = -dEnergy/dx, balance.
#include <gtest/gtest.h>

#include <random>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/math.hpp"

namespace rubble {
namespace {

constexpr double kRigidTol = 1e-9;     // relative to EA * 1e-3 (force scale of a 0.1 % strain)
constexpr double kFdTol = 2e-3;        // relative error of finite-difference gradients
constexpr double kBalanceTol = 1e-10;  // relative moment balance

struct TwoNodes {
  Vec3 x0 = Vec3::Zero(), x1 = Vec3(0.25, 0, 0);
  Quat q0 = Quat::Identity(), q1 = Quat::Identity();
  Vec3 v0 = Vec3::Zero(), v1 = Vec3::Zero(), w0 = Vec3::Zero(), w1 = Vec3::Zero();
};

BeamParams MakeParams(const TwoNodes& s) {
  BeamParams p;
  p.n0 = 0;
  p.n1 = 1;
  p.L0 = (s.x1 - s.x0).norm();
  const double a = 0.2, E = 30e9, G = 12.5e9;
  p.EA = E * a * a;
  p.EIy = E * a * a * a * a / 12.0;
  p.EIz = 0.7 * p.EIy;  // unequal, to tell the planes apart
  p.GJ = G * 0.1406 * a * a * a * a;
  p.gamma_L = 100;
  p.gamma_T = 1;
  p.gamma_B = 10;
  // Rest frame as the Model builds it for a horizontal member: e3 = Z.
  Mat3 f;
  f.col(0) = (s.x1 - s.x0).normalized();
  f.col(2) = Vec3::UnitZ();
  f.col(1) = f.col(2).cross(f.col(0));
  const Quat rest(f);
  p.b0 = s.q0.conjugate() * rest;
  p.b1 = s.q1.conjugate() * rest;
  return p;
}

struct Eval {
  BeamLoads loads;
  double energy = 0;
};

Eval Evaluate(const BeamParams& p, const TwoNodes& s, bool damping = false) {
  BeamKinematics k;
  BeamComputeKinematics(p, s.x0, s.x1, s.q0, s.q1, s.v0, s.v1, s.w0, s.w1, k);
  BeamForces f;
  const double twist = k.theta1.x() - k.theta0.x();
  BeamElasticForces(p, k.strain, k.theta0, k.theta1, twist, f);
  if (damping) BeamAddDamping(p, k, f);
  Eval out;
  BeamNodalLoads(k, f, out.loads);
  out.energy = BeamElasticEnergy(p, k.strain, k.theta0, k.theta1, twist);
  return out;
}

// Deformed state: small random displacements and rotations of both nodes.
TwoNodes Deformed(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-1, 1);
  TwoNodes s;
  const BeamParams rest = MakeParams(s);
  (void)rest;
  s.x1 += 0.25 * scale * Vec3(u(rng), u(rng), u(rng));
  s.q0 = QuatFromRotationVector(scale * Vec3(u(rng), u(rng), u(rng)));
  s.q1 = QuatFromRotationVector(scale * Vec3(u(rng), u(rng), u(rng)));
  return s;
}

TEST(Beam, RestStateHasNoLoad) {
  TwoNodes s;
  const BeamParams p = MakeParams(s);
  const Eval e = Evaluate(p, s, true);
  EXPECT_LT(e.loads.f1.norm(), 1e-6);
  EXPECT_LT(e.loads.t0.norm() + e.loads.t1.norm(), 1e-6);
  EXPECT_EQ(e.energy, 0.0);
}

TEST(Beam, RigidRotationAndTranslationGiveZeroLoad) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  TwoNodes rest;
  rest.q0 = QuatFromRotationVector(Vec3(0.3, -0.2, 0.1));  // arbitrary body frames at rest
  rest.q1 = QuatFromRotationVector(Vec3(-0.5, 0.4, 0.9));
  const BeamParams p = MakeParams(rest);
  const double force_scale = p.EA * 1e-3;
  for (int trial = 0; trial < 50; ++trial) {
    const Quat r = QuatFromRotationVector(3.0 * Vec3(u(rng), u(rng), u(rng)));  // large
    const Vec3 t = 10.0 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 spin = 5.0 * Vec3(u(rng), u(rng), u(rng));  // rigid angular velocity
    TwoNodes s;
    s.x0 = r * rest.x0 + t;
    s.x1 = r * rest.x1 + t;
    s.q0 = r * rest.q0;
    s.q1 = r * rest.q1;
    const Vec3 vt = Vec3(u(rng), u(rng), u(rng));
    s.v0 = vt + spin.cross(s.x0);
    s.v1 = vt + spin.cross(s.x1);
    s.w0 = s.w1 = spin;
    const Eval e = Evaluate(p, s, /*damping=*/true);
    EXPECT_LT(e.loads.f1.norm(), kRigidTol * force_scale) << "trial " << trial;
    EXPECT_LT(e.loads.t0.norm() / p.L0, kRigidTol * force_scale) << "trial " << trial;
    EXPECT_LT(e.loads.t1.norm() / p.L0, kRigidTol * force_scale) << "trial " << trial;
    EXPECT_LT(e.energy, 1e-18 * p.EA * p.L0) << "trial " << trial;
  }
}

TEST(Beam, MomentBalanceHoldsExactly) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    TwoNodes s = Deformed(rng, 0.05);
    const BeamParams p = MakeParams(TwoNodes{});
    const Eval e = Evaluate(p, s, true);
    const Vec3 m = e.loads.t0 + e.loads.t1 + (s.x1 - s.x0).cross(e.loads.f1);
    const double scale = e.loads.t0.norm() + e.loads.t1.norm() + p.L0 * e.loads.f1.norm();
    EXPECT_LT(m.norm(), kBalanceTol * scale) << "trial " << trial;
  }
}

// Force = -dU/dx and torque = -dU/dphi by central differences, in deformed states with
// rotations ~1e-3 rad, where the corotational moments are consistent to O(theta).
TEST(Beam, LoadsAreMinusEnergyGradient) {
  std::mt19937 rng(11);
  const BeamParams p = MakeParams(TwoNodes{});
  for (int trial = 0; trial < 20; ++trial) {
    const TwoNodes s = Deformed(rng, 1e-3);
    const Eval e = Evaluate(p, s);
    const double h = 1e-8;
    for (int node = 0; node < 2; ++node) {
      Vec3 grad_x, grad_r;
      for (int c = 0; c < 3; ++c) {
        TwoNodes a = s, b = s;
        (node ? a.x1 : a.x0)[c] += h;
        (node ? b.x1 : b.x0)[c] -= h;
        grad_x[c] = (Evaluate(p, a).energy - Evaluate(p, b).energy) / (2 * h);
        const Vec3 dphi = Vec3::Unit(c) * h;
        a = s;
        b = s;
        (node ? a.q1 : a.q0) = QuatFromRotationVector(dphi) * (node ? s.q1 : s.q0);
        (node ? b.q1 : b.q0) = QuatFromRotationVector(-dphi) * (node ? s.q1 : s.q0);
        grad_r[c] = (Evaluate(p, a).energy - Evaluate(p, b).energy) / (2 * h);
      }
      const Vec3 f = node ? e.loads.f1 : Vec3(-e.loads.f1);
      const Vec3 t = node ? e.loads.t1 : e.loads.t0;
      const double fs = e.loads.f1.norm() + (e.loads.t0.norm() + e.loads.t1.norm()) / p.L0;
      EXPECT_LT((f + grad_x).norm(), kFdTol * fs) << "trial " << trial << " node " << node;
      EXPECT_LT((t + grad_r).norm() / p.L0, kFdTol * fs) << "trial " << trial << " node " << node;
    }
  }
}

// A single element clamped at node 0 with tip displacement w and tip rotation theta has the
// exact Euler-Bernoulli stiffness: P = 12 EI/L^3 w - 6 EI/L^2 theta (tip force, plane x-z).
TEST(Beam, SingleElementMatchesEulerBernoulliStiffness) {
  TwoNodes s;
  const BeamParams p = MakeParams(s);
  const double L = p.L0, w = 1e-6, theta = 2e-6;
  s.x1 += Vec3(0, 0, w);
  s.q1 = QuatFromRotationVector(Vec3(0, -theta, 0));  // rotation that follows +z deflection
  const Eval e = Evaluate(p, s);
  // Bending in x-z is about local y (EIy). Small-displacement stiffness matrix rows.
  const double fz = -(12 * p.EIy / (L * L * L) * w - 6 * p.EIy / (L * L) * theta);
  const double my = -(-6 * p.EIy / (L * L) * w + 4 * p.EIy / L * theta);
  EXPECT_NEAR(e.loads.f1.z(), fz, 1e-6 * std::abs(fz));
  EXPECT_NEAR(e.loads.t1.y(), -my, 1e-6 * std::abs(my));
}

}  // namespace
}  // namespace rubble
