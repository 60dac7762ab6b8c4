// Contacts: overlap geometry against numerical integration, the force law against its
// potential, collisions and friction against closed forms, the exclusion rule, the neighbour
// search against brute force, the [contact] table.
#include "rubble/engine/contact.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "rubble/engine/model.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

constexpr double kQuadratureTol = 1e-9;  // relative, closed form vs Simpson
constexpr double kDerivativeTol = 1e-6;  // relative, analytic vs central difference
constexpr double kBalanceTol = 1e-12;    // relative, force/torque balance of one contact
constexpr double kMomentumTol = 1e-12;   // relative, linear momentum over a collision
constexpr double kAngularTol = 1e-7;     // relative, angular momentum over a collision
constexpr double kEnergyTol = 1e-6;      // relative, undamped collision energy
constexpr double kRestTol = 1e-6;        // relative, resting overlap vs Y^g V = m g
constexpr double kFrictionTol = 2e-3;    // relative, sliding velocity vs closed form
constexpr double kSearchTol = 1e-12;     // relative, list forces vs brute force
constexpr double kBudgetTol = 1e-4;      // energy budget drift / initial energy
constexpr double kOnsetTol = 2e-3;       // budget lag during an impact at dt = 2e-5 s

constexpr double kR = 0.1, kMass = 10.0;  // a concrete-like rubble sphere
constexpr double kG = 9.81;

// Simpson's rule with n (even) intervals.
template <typename F>
double Simpson(F f, double a, double b, int n = 2000) {
  const double h = (b - a) / n;
  double sum = f(a) + f(b);
  for (int k = 1; k < n; ++k) sum += (k % 2 ? 4.0 : 2.0) * f(a + k * h);
  return sum * h / 3.0;
}

// Loose spheres (no elements), contacts on with the paper's coefficients, gravity off.
Scene LooseScene(const std::vector<Vec3>& x, const std::vector<Vec3>& v = {}) {
  Scene sc;
  sc.source_path = "<test>";
  sc.simulation.gravity = Vec3::Zero();
  sc.simulation.t_end = 1;
  for (std::size_t i = 0; i < x.size(); ++i) {
    NodeRecord r;
    r.id = static_cast<std::int64_t>(i);
    r.x = x[i];
    if (i < v.size()) r.v = v[i];
    r.radius = kR;
    r.mass = kMass;
    sc.nodes.push_back(r);
  }
  sc.contact.enabled = true;
  return sc;
}

ContactCoefficients NoDissipation(double Y) {
  ContactCoefficients c;
  c.Y = Y;
  c.gamma_n = c.mu = c.gamma_t = c.gamma_w = 0.0;
  return c;
}

double RelErr(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

// ---------------------------------------------------------------- geometry

// Lens volume by slicing along the axis: circles of radius^2 min(r1^2 - z^2, r2^2 - (d-z)^2).
double LensBySlices(double r1, double r2, double d) {
  const double z0 = d - r2, z1 = r1;
  return Simpson(
      [&](double z) {
        const double a = r1 * r1 - z * z, b = r2 * r2 - (d - z) * (d - z);
        return kPi * std::max(0.0, std::min(a, b));
      },
      z0, z1, 20000);
}

TEST(ContactGeometry, LensVolumeMatchesSlicing) {
  for (double r2 : {0.1, 0.07, 0.03}) {
    for (double f : {0.01, 0.2, 0.6}) {
      const double r1 = 0.1;
      const double delta = f * 2.0 * std::min(r1, r2);
      const double exact = LensVolume(r1, r2, delta);
      // The sliced integrand has a kink at the lens plane: split there.
      const double d = r1 + r2 - delta;
      const double l1 = LensPlaneDistance(r1, r2, d);
      const double slices =
          Simpson([&](double z) { return kPi * (r2 * r2 - (d - z) * (d - z)); }, d - r2, l1,
                  20000) +
          Simpson([&](double z) { return kPi * (r1 * r1 - z * z); }, l1, r1, 20000);
      EXPECT_LT(RelErr(exact, slices), kQuadratureTol) << r2 << " " << f;
      EXPECT_LT(RelErr(exact, LensBySlices(r1, r2, d)), 1e-5);
    }
  }
}

TEST(ContactGeometry, LensVolumeLimits) {
  // Small overlap: pi R_eff delta^2; full inclusion: the smaller sphere.
  const double r1 = 0.1, r2 = 0.05, delta = 1e-6;
  EXPECT_LT(RelErr(LensVolume(r1, r2, delta), kPi * (r1 * r2 / (r1 + r2)) * delta * delta), 1e-4);
  EXPECT_DOUBLE_EQ(LensVolume(r1, r2, 2 * r2 + 1e-3), 4.0 / 3.0 * kPi * r2 * r2 * r2);
  EXPECT_EQ(LensVolume(r1, r2, -1e-3), 0.0);
}

TEST(ContactGeometry, CapVolumeMatchesSlicing) {
  for (double h : {1e-4, 0.02, 0.1, 0.17}) {
    const double slices =
        Simpson([&](double z) { return kPi * (kR * kR - z * z); }, kR - h, kR, 20000);
    EXPECT_LT(RelErr(CapVolume(kR, h), slices), kQuadratureTol) << h;
  }
  EXPECT_DOUBLE_EQ(CapVolume(kR, 2.5 * kR), 4.0 / 3.0 * kPi * kR * kR * kR);
}

TEST(ContactGeometry, VolumeIntegralsMatchQuadrature) {
  for (double r2 : {0.1, 0.04}) {
    // Both branches of the lens integral (series below t = 0.25, logarithm above).
    for (double delta : {1e-5, 0.01, 0.03, 0.06, 0.079}) {
      const double q = Simpson([&](double x) { return LensVolume(0.1, r2, x); }, 0.0, delta);
      EXPECT_LT(RelErr(LensVolumeIntegral(0.1, r2, delta), q), kQuadratureTol)
          << r2 << " " << delta;
    }
  }
  for (double h : {1e-5, 0.05, 0.15}) {
    const double q = Simpson([&](double x) { return CapVolume(kR, x); }, 0.0, h);
    EXPECT_LT(RelErr(CapVolumeIntegral(kR, h), q), kQuadratureTol) << h;
  }
}

TEST(ContactGeometry, VolumeDerivativeIsContactArea) {
  // dV/d delta = pi a^2: the contact stiffness Y pi a^2.
  for (double delta : {0.002, 0.03, 0.09}) {
    const double e = 1e-7;
    const double lens =
        (LensVolume(0.1, 0.06, delta + e) - LensVolume(0.1, 0.06, delta - e)) / (2 * e);
    EXPECT_LT(RelErr(lens, kPi * LensContactRadius2(0.1, 0.06, delta)), kDerivativeTol);
    const double cap = (CapVolume(kR, delta + e) - CapVolume(kR, delta - e)) / (2 * e);
    EXPECT_LT(RelErr(cap, kPi * CapContactRadius2(kR, delta)), kDerivativeTol);
  }
}

// ---------------------------------------------------------------- force law

TEST(ContactLaw, ForceIsMinusEnergyDerivative) {
  const ContactCoefficients c = NoDissipation(1e7);
  const double ra = 0.1, rb = 0.07;
  for (double delta : {1e-4, 0.01, 0.05}) {
    const double d = ra + rb - delta;
    PairLoads l;
    double p = 0;
    ASSERT_TRUE(SpherePairContact(c, Vec3::Zero(), Vec3(d, 0, 0), Vec3::Zero(), Vec3::Zero(),
                                  Vec3::Zero(), Vec3::Zero(), ra, rb, l, p));
    const double e = 1e-7;
    // E(d) = Y int V: the force on b along +x is -dE/dd = +dE/d delta.
    const double dE =
        c.Y * (LensVolumeIntegral(ra, rb, delta + e) - LensVolumeIntegral(ra, rb, delta - e)) /
        (2 * e);
    EXPECT_LT(RelErr(l.f.x(), dE), kDerivativeTol) << delta;
    EXPECT_EQ(p, 0.0);
  }
  const ContactCoefficients g = NoDissipation(5e7);
  for (double h : {1e-4, 0.01, 0.05}) {
    Vec3 f = Vec3::Zero(), t = Vec3::Zero(), fd = Vec3::Zero();
    double p = 0;
    ASSERT_TRUE(GroundContact(g, Vec3(0, 0, kR - h), Vec3::Zero(), Vec3::Zero(), kR, f, t, fd, p));
    EXPECT_EQ(fd.norm(), 0.0);
    const double e = 1e-7;
    const double dE = g.Y * (CapVolumeIntegral(kR, h + e) - CapVolumeIntegral(kR, h - e)) / (2 * e);
    EXPECT_LT(RelErr(f.z(), dE), kDerivativeTol) << h;
  }
}

TEST(ContactLaw, NormalForceIsNeverAttractive) {
  ContactCoefficients c;  // paper's values
  Vec3 f = Vec3::Zero(), t = Vec3::Zero(), fd = Vec3::Zero();
  double p = 0;
  // Leaving the ground fast: Y V + gamma_n u < 0 would pull; the force is zero instead.
  ASSERT_TRUE(
      GroundContact(c, Vec3(0, 0, kR - 1e-3), Vec3(0, 0, 5), Vec3::Zero(), kR, f, t, fd, p));
  EXPECT_EQ(f.z(), 0.0);
  EXPECT_EQ(fd.z(), -c.Y * CapVolume(kR, kR - (kR - 1e-3)));  // cancels the elastic part
  EXPECT_GE(p, 0.0);  // the elastic energy released is dissipated, not returned
  PairLoads l;
  ASSERT_TRUE(SpherePairContact(c, Vec3::Zero(), Vec3(0.19, 0, 0), Vec3(-3, 0, 0), Vec3(3, 0, 0),
                                Vec3::Zero(), Vec3::Zero(), kR, kR, l, p));
  EXPECT_EQ(l.f.x(), 0.0);
  EXPECT_GE(p, 0.0);
}

TEST(ContactLaw, LoadsBalanceAndConserveAngularMomentum) {
  ContactCoefficients c;
  c.mu = 0.3;
  const Vec3 xa(0.3, -0.2, 1.0), xb = xa + Vec3(0.12, 0.08, -0.05);
  const Vec3 va(1, 2, -0.5), vb(-2, 0.3, 0.4), wa(3, -1, 2), wb(-4, 5, 1);
  PairLoads l;
  double p = 0;
  ASSERT_TRUE(SpherePairContact(c, xa, xb, va, vb, wa, wb, kR, 0.08, l, p));
  // Force on a is -f; torques about the origin: xa x (-f) + xb x f + ta + tb = 0.
  const Vec3 moment = xa.cross(-l.f) + xb.cross(l.f) + l.ta + l.tb;
  const double scale = l.f.norm() * xa.norm() + l.ta.norm() + l.tb.norm();
  EXPECT_LT(moment.norm() / scale, kBalanceTol);
  // Dissipated power = -(power of the contact loads) - d/dt(elastic energy).
  const double load_power = -l.f.dot(va) + l.f.dot(vb) + l.ta.dot(wa) + l.tb.dot(wb);
  const Vec3 n = (xb - xa).normalized();
  const double ddelta = -(vb - va).dot(n);
  const double delta = kR + 0.08 - (xb - xa).norm();
  const double elastic_rate = c.Y * LensVolume(kR, 0.08, delta) * ddelta;
  EXPECT_LT(RelErr(p, -load_power - elastic_rate), 1e-10);
  EXPECT_GT(p, 0.0);
}

// ---------------------------------------------------------------- dynamics

TEST(ContactDynamics, HeadOnUndampedCollisionConservesMomentumAndEnergy) {
  Scene sc = LooseScene({Vec3(0, 0, 1), Vec3(0.25, 0, 1)}, {Vec3(1, 0, 0), Vec3(-1, 0, 0)});
  sc.contact.sphere_sphere = NoDissipation(1e7);
  sc.contact.ground = false;
  sc.simulation.dt = 1e-5;
  Simulation sim(sc, 1);
  const Energies e0 = sim.model().ComputeEnergies();
  double min_gap = 1;
  for (int k = 0; k < 8000; ++k) {
    sim.Advance(1);
    const NodeState& s = sim.model().nodes();
    min_gap = std::min(min_gap, (s.x[1] - s.x[0]).norm() - 2 * kR);
    const Energies e = sim.model().ComputeEnergies();
    ASSERT_LT(RelErr(e.kinetic + e.contact_elastic, e0.kinetic), kEnergyTol) << k;
    const Vec3 p = kMass * (s.v[0] + s.v[1]);
    ASSERT_LT(p.norm() / (kMass * 1.0), kMomentumTol);
  }
  const NodeState& s = sim.model().nodes();
  EXPECT_LT(min_gap, -0.02);                    // they did collide (delta_max ~ 0.027 m)
  EXPECT_GT((s.x[1] - s.x[0]).norm(), 2 * kR);  // and separated
  // Equal masses, elastic: velocities exchanged.
  EXPECT_NEAR(s.v[0].x(), -1.0, kEnergyTol);
  EXPECT_NEAR(s.v[1].x(), 1.0, kEnergyTol);
  EXPECT_EQ(sim.model().ComputeEnergies().contact_elastic, 0.0);
}

TEST(ContactDynamics, SphereRestsWhereGroundForceBalancesWeight) {
  Scene sc = LooseScene({Vec3(0, 0, kR + 0.01)});
  sc.simulation.gravity = Vec3(0, 0, -kG);
  sc.contact.sphere_ground.gamma_n = 1000;  // about critical, settles in ~0.1 s
  sc.simulation.dt = 1e-4;
  Simulation sim(sc, 1);
  sim.Advance(20000);
  const NodeState& s = sim.model().nodes();
  const double h = kR - s.x[0].z();
  EXPECT_LT(RelErr(sc.contact.sphere_ground.Y * CapVolume(kR, h), kMass * kG), kRestTol)
      << "h = " << h;
  EXPECT_LT(s.v[0].norm(), 1e-6);
}

TEST(ContactDynamics, DampedBounceLosesEnergyMonotonicallyAndLeavesTheGround) {
  // No gravity: the sphere hits the ground, is pushed back out and flies off more slowly.
  Scene sc = LooseScene({Vec3(0, 0, kR + 0.005)}, {Vec3(0.3, 0, -1)});
  sc.contact.sphere_ground.gamma_n = 300;  // underdamped for this impact
  sc.contact.sphere_ground.mu = 0.5;
  sc.simulation.dt = 2e-5;
  Simulation sim(sc, 1);
  const double total0 = sim.model().ComputeEnergies().Total();
  const double e_start = sim.model().ComputeEnergies().kinetic;
  double mech_last = e_start, deviation = 0.0;
  bool touched = false;
  for (int k = 0; k < 10000; ++k) {
    sim.Advance(1);
    const Energies e = sim.model().ComputeEnergies();
    const double mech = e.kinetic + e.contact_elastic;
    ASSERT_LE(mech, mech_last * (1 + 1e-12)) << k;
    mech_last = mech;
    touched = touched || e.contact_elastic > 0;
    deviation = std::max(deviation, std::abs(e.Total() - total0));
  }
  // The damping force jumps at contact onset (gamma_n u at zero overlap), which the
  // integrators resolve with an O(dt) lag: the budget is off by that during the contact and
  // closes once it is over.
  EXPECT_LT(deviation, kOnsetTol * e_start);
  EXPECT_LT(std::abs(sim.model().ComputeEnergies().Total() - total0), kBudgetTol * e_start);
  const NodeState& s = sim.model().nodes();
  EXPECT_TRUE(touched);
  EXPECT_GT(s.x[0].z(), kR);  // left the ground: no attraction held it
  EXPECT_GT(s.v[0].z(), 0.0);
  EXPECT_LT(s.v[0].z(), 1.0);  // restitution < 1
  EXPECT_GT(sim.model().ComputeEnergies().contact_dissipated, 0.0);
}

// Sphere on the ground at its equilibrium overlap, sliding along +x without spin.
Scene SlidingScene(double mu, double gamma_t, double v0) {
  // Equilibrium cap depth: Y^g V(h) = m g (Newton on the cubic).
  const double Yg = 5e7;
  double h = 1e-3;
  for (int k = 0; k < 50; ++k) {
    h -= (Yg * CapVolume(kR, h) - kMass * kG) / (Yg * kPi * CapContactRadius2(kR, h));
  }
  Scene sc = LooseScene({Vec3(0, 0, kR - h)}, {Vec3(v0, 0, 0)});
  sc.simulation.gravity = Vec3(0, 0, -kG);
  sc.contact.sphere_ground.mu = mu;
  sc.contact.sphere_ground.gamma_t = gamma_t;
  sc.contact.sphere_ground.gamma_w = 0;
  return sc;
}

TEST(ContactFriction, CoulombSlidingDeceleratesAtMuG) {
  const double mu = 0.3, v0 = 2.0;
  Scene sc = SlidingScene(mu, 1e4, v0);
  Simulation sim(sc, 1);
  const double t1 = 0.1;  // slip lasts v0 / (mu g (1 + m l^2 / I)) ~ 0.19 s
  sim.Advance(static_cast<std::int64_t>(std::llround(t1 / sim.dt())));
  const NodeState& s = sim.model().nodes();
  const double t = sim.time();
  EXPECT_LT(RelErr(s.v[0].x(), v0 - mu * kG * t), kFrictionTol) << s.v[0].x();
  // The friction torque spins it up: I dw/dt = mu m g l.
  const double l = s.x[0].z();
  EXPECT_LT(RelErr(s.w[0].y(), mu * kMass * kG * l * t / s.inertia[0]), 5 * kFrictionTol);
}

TEST(ContactFriction, FrictionTorqueBringsSlidingSphereToRolling) {
  const double v0 = 2.0;
  Scene sc = SlidingScene(0.3, 1e4, v0);
  Simulation sim(sc, 1);
  const double l = sc.nodes[0].x.z();
  sim.Advance(static_cast<std::int64_t>(std::llround(0.5 / sim.dt())));
  const NodeState& s = sim.model().nodes();
  // Angular momentum about the contact line is conserved: m v l + I w = m v0 l.
  const double v_roll = v0 / (1.0 + s.inertia[0] / (kMass * l * l));
  EXPECT_LT(RelErr(s.v[0].x(), v_roll), kFrictionTol);
  EXPECT_LT(std::abs(s.v[0].x() - s.w[0].y() * s.x[0].z()), 1e-3 * v0);  // rolls
}

TEST(ContactFriction, ViscousSlipDecaysExponentially) {
  // The paper's regime: the Coulomb cap mu F_n far above gamma_t |v_t|.
  const double v0 = 0.5, gamma_t = 50.0;
  Scene sc = SlidingScene(1e4, gamma_t, v0);
  Simulation sim(sc, 1);
  const double l = sc.nodes[0].x.z();
  sim.Advance(static_cast<std::int64_t>(std::llround(0.05 / sim.dt())));
  const NodeState& s = sim.model().nodes();
  const double rate = gamma_t * (1.0 / kMass + l * l / s.inertia[0]);
  const double slip = s.v[0].x() - s.w[0].y() * s.x[0].z();
  EXPECT_LT(RelErr(slip, v0 * std::exp(-rate * sim.time())), 5 * kFrictionTol) << slip;
}

// ---------------------------------------------------------------- static friction (spring law)

constexpr double kStickTol = 1e-7;  // [m] creep of a sticking block over 0.5 s (viscous: 1.4 mm)

// A rigid-ish block on the ground: two spheres of kMass joined by one element along x, at
// their resting overlap, under gravity tilted by theta about y (an incline along +x), with
// the spring friction law on the ground (mu_static 0.6). A block cannot roll, so it sticks
// below tan(theta) = mu_static and slides above it. Ground damping 2e3 N s/m (near
// critical), so that the block settles in its normal direction within 0.2 s (the paper's
// 1e5 is overdamped: it sinks in for seconds).
Scene BlockOnIncline(double tan_theta, FrictionLaw law) {
  Scene sc = test::LineScene(1, 0.3, 0.05, Vec3::UnitX(), kR, Support::kFree);
  const double Yg = 5e7, cos_t = 1.0 / std::sqrt(1.0 + tan_theta * tan_theta);
  double h = 1e-3;  // resting cap depth under m g cos(theta)
  for (int k = 0; k < 50; ++k) {
    h -= (Yg * CapVolume(kR, h) - kMass * kG * cos_t) / (Yg * kPi * CapContactRadius2(kR, h));
  }
  for (NodeRecord& r : sc.nodes) {
    r.mass = kMass;
    r.x.z() = kR - h;
  }
  sc.simulation.gravity = kG * Vec3(tan_theta * cos_t, 0.0, -cos_t);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  sc.contact.enabled = true;
  sc.contact.friction = law;
  sc.contact.sphere_ground.mu_static = 0.6;
  sc.contact.sphere_ground.gamma_n = 2e3;
  return sc;
}

double MeanX(const NodeState& s) { return 0.5 * (s.x[0].x() + s.x[1].x()); }

TEST(ContactSpringFriction, BlockSticksBelowTheFrictionAngleAcrossRebuilds) {
  Scene sc = BlockOnIncline(0.3, FrictionLaw::kSpring);
  // A third sphere far off, flying fast, makes the list rebuild every few steps: the
  // springs must survive each rebuild (a lost spring lets the block slip m g sin / k_t).
  NodeRecord flyer = sc.nodes[0];
  flyer.id = 2;
  flyer.x = Vec3(0, 50, 100);
  flyer.v = Vec3(0, 10, 0);
  sc.nodes.push_back(flyer);
  Simulation sim(sc, 1);
  // Settling (element and springs, time constant ~0.13 s) decays to < 1e-7 m/s by 1.5 s.
  sim.Advance(static_cast<std::int64_t>(std::llround(1.5 / sim.dt())));
  const double x_half = MeanX(sim.model().nodes());
  const std::int64_t rebuilds = sim.model().contacts().stats().rebuilds;
  sim.Advance(static_cast<std::int64_t>(std::llround(0.5 / sim.dt())));
  const NodeState& s = sim.model().nodes();
  EXPECT_LT(std::abs(MeanX(s) - x_half), kStickTol) << "creeps";
  EXPECT_LT(s.v[0].norm() + s.v[1].norm(), 1e-7);
  EXPECT_GT(sim.model().contacts().stats().rebuilds - rebuilds, 50);
  EXPECT_EQ(sim.model().contacts().stats().touching_ground, 2);
  // The spring holds the whole downhill pull with an elastic slip of m g sin / k_t (< 1 mm).
  EXPECT_LT(std::abs(MeanX(s) - sc.nodes[0].x.x() - 0.15), 1e-3);
}

TEST(ContactSpringFriction, ViscousLawLetsTheSameBlockCreepAtTheClosedFormSpeed) {
  // The paper's history-free law on the same incline: the block slides on at the speed
  // where gamma_t^g v balances m g sin(theta) per sphere.
  Scene sc = BlockOnIncline(0.3, FrictionLaw::kViscous);
  Simulation sim(sc, 1);
  sim.Advance(static_cast<std::int64_t>(std::llround(0.5 / sim.dt())));
  const double sin_t = 0.3 / std::sqrt(1.0 + 0.09);
  const double v = kMass * kG * sin_t / sc.contact.sphere_ground.gamma_t;
  const NodeState& s = sim.model().nodes();
  EXPECT_LT(RelErr(0.5 * (s.v[0].x() + s.v[1].x()), v), kFrictionTol);
}

TEST(ContactSpringFriction, BlockSlidesAboveTheFrictionAngleAtCoulombAcceleration) {
  const double tan_t = 1.2, mu = 0.6;
  Scene sc = BlockOnIncline(tan_t, FrictionLaw::kSpring);
  Simulation sim(sc, 1);
  const Energies e0 = sim.model().ComputeEnergies();
  sim.Advance(static_cast<std::int64_t>(std::llround(0.2 / sim.dt())));
  const double v1 = 0.5 * (sim.model().nodes().v[0].x() + sim.model().nodes().v[1].x());
  const double t1 = sim.time();
  sim.Advance(static_cast<std::int64_t>(std::llround(0.3 / sim.dt())));
  const NodeState& s = sim.model().nodes();
  const double a = (0.5 * (s.v[0].x() + s.v[1].x()) - v1) / (sim.time() - t1);
  const double cos_t = 1.0 / std::sqrt(1.0 + tan_t * tan_t), sin_t = tan_t * cos_t;
  EXPECT_LT(RelErr(a, kG * (sin_t - mu * cos_t)), kFrictionTol) << a;
  // The budget closes: friction work (incl. the springs' elastic slip) in the dissipation.
  const Energies e = sim.model().ComputeEnergies();
  EXPECT_GT(e.contact_dissipated, 0.0);
  EXPECT_LT(std::abs(e.Total() - e0.Total()) / e.MovedSince(e0), kBudgetTol);
}

TEST(ContactSpringFriction, TrialEvaluationsLeaveTheSpringsAlone) {
  // ComputeForces without commit (an integrator's start-up) must not move the history:
  // evaluating twice at the same state gives the same loads.
  Scene sc = BlockOnIncline(0.3, FrictionLaw::kSpring);
  Simulation sim(sc, 1);
  sim.Advance(1000);
  NodeLoads a, b;
  a.Resize(2);
  b.Resize(2);
  sim.model().set_time(sim.time() + 0.01);  // a long trial step
  sim.model().ComputeForces(a, /*commit=*/false);
  sim.model().ComputeForces(b, /*commit=*/false);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a.f[i], b.f[i]);
    EXPECT_EQ(a.t[i], b.t[i]);
  }
}

TEST(ContactDynamics, OffCentreCollisionWithFrictionConservesMomenta) {
  Scene sc =
      LooseScene({Vec3(0, 0, 1), Vec3(0.3, 0.08, 1.02)}, {Vec3(2, 0.1, 0), Vec3(-1, 0, 0.2)});
  sc.nodes[0].w = Vec3(3, 0, -5);
  sc.nodes[1].w = Vec3(0, 8, 1);
  sc.nodes[1].mass = 7.0;
  sc.nodes[1].radius = 0.08;
  sc.contact.sphere_sphere.gamma_n = 200;
  sc.contact.sphere_sphere.mu = 0.4;
  sc.contact.sphere_sphere.gamma_t = 300;
  sc.contact.sphere_sphere.gamma_w = 0.5;
  sc.contact.ground = false;
  sc.simulation.dt = 1e-5;
  Simulation sim(sc, 1);
  auto momenta = [&](Vec3& p, Vec3& L) {
    const NodeState& s = sim.model().nodes();
    p.setZero();
    L.setZero();
    for (std::size_t i = 0; i < 2; ++i) {
      p += s.mass[i] * s.v[i];
      L += s.mass[i] * s.x[i].cross(s.v[i]) + s.inertia[i] * s.w[i];
    }
  };
  Vec3 p0, L0, p1, L1;
  momenta(p0, L0);
  sim.Advance(15000);
  momenta(p1, L1);
  EXPECT_LT((p1 - p0).norm() / p0.norm(), kMomentumTol);
  EXPECT_LT((L1 - L0).norm() / L0.norm(), kAngularTol);
  const Energies e = sim.model().ComputeEnergies();
  EXPECT_GT(e.contact_dissipated, 0.0);
  EXPECT_EQ(e.contact_elastic, 0.0);  // separated again
}

TEST(ContactDynamics, PileEnergyBudgetCloses) {
  // 27 spheres dropped in a loose lattice onto the ground, the paper's coefficients.
  std::vector<Vec3> x;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.01, 0.01);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        x.emplace_back(0.21 * i + jitter(rng), 0.21 * j + jitter(rng), 0.15 + 0.21 * k);
  Scene sc = LooseScene(x);
  sc.simulation.gravity = Vec3(0, 0, -kG);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  Simulation sim(sc, 2);
  const Energies e0 = sim.model().ComputeEnergies();
  sim.Advance(static_cast<std::int64_t>(0.6 / sim.dt()));
  const Energies e = sim.model().ComputeEnergies();
  EXPECT_GT(e.contact_dissipated, 0.5 * (e0.gravitational - e.gravitational));
  EXPECT_LT(std::abs(e.Total() - e0.Total()) / std::abs(e0.gravitational), kBudgetTol);
  EXPECT_GT(sim.model().contacts().stats().rebuilds, 1);
}

// ---------------------------------------------------------------- who collides

TEST(ContactExclusion, IntactElementPreventsContactUntilRemoved) {
  // Two nodes 0.3 m apart with radii 0.2 m: overlapping, joined by an element.
  Scene sc = test::LineScene(1, 0.3, 0.05, Vec3::UnitX(), 0.2, Support::kFree);
  for (NodeRecord& r : sc.nodes) r.x.z() = 1.0;
  Scene off = sc;
  sc.contact.enabled = true;
  Model with(sc), without(off);
  NodeLoads a, b;
  a.Resize(2);
  b.Resize(2);
  with.ComputeForces(a);
  without.ComputeForces(b);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a.f[i], b.f[i]);
    EXPECT_EQ(a.t[i], b.t[i]);
  }
  EXPECT_EQ(with.ComputeEnergies().contact_elastic, 0.0);
  with.RemoveElement(0, 0.0);
  with.ComputeForces(a);
  const double force = 1e7 * LensVolume(0.2, 0.2, 0.1);
  EXPECT_LT(RelErr(a.f[1].x(), force), 1e-12);
  EXPECT_LT(RelErr(-a.f[0].x(), force), 1e-12);
  EXPECT_GT(with.ComputeEnergies().contact_elastic, 0.0);
}

TEST(ContactExclusion, FreedPairRepelsWithClosedBudgetAcrossRebuilds) {
  // The element fails with the spheres overlapping: they are pushed apart (first from the
  // extra list, then, once they moved half the skin, from a rebuilt list).
  Scene sc = test::LineScene(1, 0.3, 0.05, Vec3::UnitX(), 0.2, Support::kFree);
  for (NodeRecord& r : sc.nodes) r.x.z() = 1.0;
  sc.contact.enabled = true;
  sc.contact.sphere_sphere.gamma_n = 20;
  sc.contact.sphere_sphere.gamma_w = 0.01;
  sc.nodes[0].w = Vec3(0, 0, 5);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  sc.simulation.dt = 1e-6;
  Simulation sim(sc, 1);
  sim.model().RemoveElement(0, 0.0);
  sim.integrator().Restart(sim.model());
  const Energies e0 = sim.model().ComputeEnergies();
  ASSERT_GT(e0.contact_elastic, 0.0);
  sim.Advance(20000);
  const Energies e = sim.model().ComputeEnergies();
  const NodeState& s = sim.model().nodes();
  EXPECT_GT((s.x[1] - s.x[0]).norm(), 0.4);  // separated
  EXPECT_GE(sim.model().contacts().stats().rebuilds, 2);
  EXPECT_GT(e.contact_dissipated, 0.0);
  EXPECT_LT(std::abs(e.Total() - e0.Total()) / e0.contact_elastic, kBudgetTol);
}

TEST(ContactExclusion, RestOverlapThroughTwoIntactElementsIsExcluded) {
  // Line 0-1-2 with 0.3 m elements and radii 0.35 m: 0 and 2 overlap at rest (rule b).
  Scene sc = test::LineScene(2, 0.6, 0.05, Vec3::UnitX(), 0.35, Support::kFree);
  for (NodeRecord& r : sc.nodes) r.x.z() = 2.0;
  sc.contact.enabled = true;
  Model m(sc);
  NodeLoads l;
  l.Resize(3);
  m.ComputeForces(l);
  EXPECT_EQ(m.ComputeEnergies().contact_elastic, 0.0);
  m.RemoveElement(1, 0.0);  // 1-2 fails: 1-2 and 0-2 may collide, 0-1 still bonded
  m.ComputeForces(l);
  const double e12 = 1e7 * LensVolumeIntegral(0.35, 0.35, 0.4);
  const double e02 = 1e7 * LensVolumeIntegral(0.35, 0.35, 0.1);
  EXPECT_LT(RelErr(m.ComputeEnergies().contact_elastic, e12 + e02), 1e-12);
}

TEST(ContactExclusion, HeldNodesTouchNeitherGroundNorEachOther) {
  Scene sc = LooseScene({Vec3(0, 0, 0), Vec3(0.15, 0, 0)});
  sc.nodes[0].support = Support::kClamped;
  sc.nodes[1].support = Support::kPinned;
  Model m(sc);
  NodeLoads l;
  l.Resize(2);
  m.ComputeForces(l);
  EXPECT_EQ(m.ComputeEnergies().contact_elastic, 0.0);
  EXPECT_EQ(m.contacts().stats().pairs, 0);
}

// ---------------------------------------------------------------- neighbour search

Scene RandomCloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3> x, v;
  const double side = 1.2 * std::cbrt(n / 400.0);  // same density for every n
  for (int i = 0; i < n; ++i) {
    x.emplace_back(side * u(rng), side * u(rng), 0.5 * side * u(rng));
    v.emplace_back(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
  }
  Scene sc = LooseScene(x, v);
  std::uniform_real_distribution<double> r(0.05, 0.1);
  for (NodeRecord& node : sc.nodes) {
    node.radius = r(rng);
    node.w = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 10.0;
  }
  sc.contact.sphere_sphere.mu = 0.4;
  return sc;
}

TEST(ContactSearch, ListForcesMatchBruteForce) {
  const Scene sc = RandomCloud(400, 3);
  Model m(sc);
  NodeLoads l;
  l.Resize(m.NumNodes());
  m.ComputeForces(l);
  const NodeState& s = m.nodes();
  std::vector<Vec3> f(s.size(), Vec3::Zero()), t(s.size(), Vec3::Zero());
  int contacts = 0;
  for (std::size_t a = 0; a < s.size(); ++a) {
    for (std::size_t b = a + 1; b < s.size(); ++b) {
      PairLoads pl;
      double p;
      if (!SpherePairContact(sc.contact.sphere_sphere, s.x[a], s.x[b], s.v[a], s.v[b], s.w[a],
                             s.w[b], s.radius[a], s.radius[b], pl, p))
        continue;
      ++contacts;
      f[a] -= pl.f;
      f[b] += pl.f;
      t[a] += pl.ta;
      t[b] += pl.tb;
    }
    double p;
    Vec3 fd = Vec3::Zero();
    GroundContact(sc.contact.sphere_ground, s.x[a], s.v[a], s.w[a], s.radius[a], f[a], t[a], fd, p);
  }
  ASSERT_GT(contacts, 200);
  double scale = 0;
  for (std::size_t i = 0; i < s.size(); ++i) scale = std::max(scale, f[i].norm());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 expected = f[i] + s.mass[i] * m.gravity();
    EXPECT_LT((l.f[i] - expected).norm() / scale, kSearchTol) << i;
    EXPECT_LT((l.t[i] - t[i]).norm() / scale, kSearchTol) << i;
  }
}

TEST(ContactSearch, ForcesDoNotDependOnThreadCount) {
  const Scene sc = RandomCloud(6000, 5);  // above the parallel threshold of every loop
  Model m1(sc), m2(sc);
  m1.SetThreads(1);
  m2.SetThreads(2);
  NodeLoads a, b;
  a.Resize(m1.NumNodes());
  b.Resize(m2.NumNodes());
  m1.ComputeForces(a);
  m2.ComputeForces(b);
  for (std::size_t i = 0; i < m1.NumNodes(); ++i) {
    ASSERT_EQ(a.f[i], b.f[i]) << i;
    ASSERT_EQ(a.t[i], b.t[i]) << i;
  }
}

// The pair law's SIMD lanes: every width this build and CPU have (2, and 4 with AVX) gives the
// same loads bit for bit, on a cloud where the Coulomb branch binds for some pairs (mu 0.4),
// with spheres one inside the other and coincident centres (the lanes' fallback), and batches
// cut short at every owner's end of the list.
TEST(ContactSearch, PairLanesOfEveryWidthGiveTheSameLoads) {
  Scene sc = RandomCloud(6000, 11);
  const NodeRecord base = sc.nodes[0];
  for (int k = 0; k < 3; ++k) {  // a small sphere inside node 0's, and two on its centre
    NodeRecord r = base;
    r.id = static_cast<std::int64_t>(sc.nodes.size());
    r.radius = 0.3 * *base.radius;
    if (k == 0) r.x += Vec3(0.2, 0.1, 0.0) * *base.radius;
    sc.nodes.push_back(r);
  }
  std::vector<int> widths;
  for (int w : {2, 4}) {
    if (ContactModel::PairLanesAvailable(w)) widths.push_back(w);
  }
  ASSERT_FALSE(widths.empty());
  NodeLoads ref;
  std::int64_t touching = 0;
  for (int w : widths) {
    for (int threads : {1, 2}) {
      Model m(sc);
      m.SetThreads(threads);
      m.SetContactPairLanes(w);
      EXPECT_EQ(m.contacts().pair_lanes(), w);
      NodeLoads l;
      l.Resize(m.NumNodes());
      m.ComputeForces(l);
      if (ref.f.empty()) {
        ref = l;
        touching = m.contacts().stats().touching;
        continue;
      }
      EXPECT_EQ(m.contacts().stats().touching, touching);
      for (std::size_t i = 0; i < m.NumNodes(); ++i) {
        ASSERT_EQ(l.f[i], ref.f[i]) << "width " << w << ", node " << i;
        ASSERT_EQ(l.t[i], ref.t[i]) << "width " << w << ", node " << i;
      }
    }
  }
  EXPECT_GT(touching, 1000);
  if (!ContactModel::PairLanesAvailable(4)) GTEST_SKIP() << "no 4-lane pair law on this CPU";
}

TEST(ContactSearch, PairLanesOfAnotherWidthAreRefused) {
  Model m(RandomCloud(50, 1));
  EXPECT_THROW(m.SetContactPairLanes(3), std::invalid_argument);
  EXPECT_THROW(m.SetContactPairLanes(8), std::invalid_argument);
}

// A heap first in the node order, then loose debris (a collapse: what has landed, and what
// still falls in small pieces): the threads' owner ranges split pass 1's work (a sphere plus
// its listed pairs) evenly, so the range of the heap holds fewer spheres than the other, where
// a split by spheres gave its thread most of the pairs. The loads are those of one thread,
// bit for bit, at 2 and 3 threads.
TEST(ContactSearch, OwnerRangesSplitTheWorkNotTheSpheres) {
  std::vector<Vec3> x;
  for (int i = 0; i < 18; ++i) {  // a touching lattice block, 18 x 18 x 9 = 2916 spheres
    for (int j = 0; j < 18; ++j) {
      for (int k = 0; k < 9; ++k) x.emplace_back(2 * kR * i, 2 * kR * j, kR + 2 * kR * k);
    }
  }
  for (int i = 0; i < 27; ++i) {  // touching pairs far apart and above it: 2916 spheres
    for (int j = 0; j < 54; ++j) {
      x.emplace_back(8 * kR * i, 8 * kR * j, 50.0);
      x.emplace_back(8 * kR * i + 2 * kR, 8 * kR * j, 50.0);
    }
  }
  const Scene sc = LooseScene(x, std::vector<Vec3>(x.size(), Vec3(0, 0, -1)));
  ASSERT_GE(x.size(), 4096u);  // the contact loops run in parallel
  Model m1(sc), m2(sc), m3(sc);
  m1.SetThreads(1);
  m2.SetThreads(2);
  m3.SetThreads(3);
  NodeLoads a, b, c;
  a.Resize(m1.NumNodes());
  b.Resize(m2.NumNodes());
  c.Resize(m3.NumNodes());
  m1.ComputeForces(a);
  m2.ComputeForces(b);
  m3.ComputeForces(c);
  for (std::size_t i = 0; i < m1.NumNodes(); ++i) {
    ASSERT_EQ(a.f[i], b.f[i]) << i;
    ASSERT_EQ(a.t[i], b.t[i]) << i;
    ASSERT_EQ(a.f[i], c.f[i]) << i;
    ASSERT_EQ(a.t[i], c.t[i]) << i;
  }
  for (const Model* m : {&m2, &m3}) {
    const auto ranges = m->contacts().OwnerRanges();
    ASSERT_EQ(ranges.size(), m == &m2 ? 2u : 3u);
    std::int64_t work = 0, most = 0, spheres = 0, pairs = 0;
    for (const auto& r : ranges) {
      work += r.spheres + r.pairs;
      most = std::max(most, r.spheres + r.pairs);
      spheres += r.spheres;
      pairs += r.pairs;
    }
    EXPECT_EQ(spheres, static_cast<std::int64_t>(x.size()));  // every sphere is active here
    EXPECT_GT(pairs,
              3 * 2916 * 9 / 10);  // the block's 3 forward pairs per sphere (fewer at its faces)
    // Even to one sphere's work (at most 3 forward pairs + 1 here).
    const std::int64_t n = static_cast<std::int64_t>(ranges.size());
    EXPECT_LE(most, (work + n - 1) / n + 4) << n;
    // The heap's range holds clearly fewer spheres than an even split by spheres.
    EXPECT_LT(ranges[0].spheres, spheres / n * 8 / 10) << n;
  }
}

TEST(ContactSearch, RebuildsOnlyAfterMovingHalfTheSkin) {
  Scene sc = RandomCloud(200, 9);
  sc.contact.skin = 0.02;
  Model m(sc);
  NodeLoads l;
  l.Resize(m.NumNodes());
  m.ComputeForces(l);
  ASSERT_EQ(m.contacts().stats().rebuilds, 1);
  m.nodes().x[17] += Vec3(0.0099, 0, 0);
  m.ComputeForces(l);
  EXPECT_EQ(m.contacts().stats().rebuilds, 1);
  m.nodes().x[17] += Vec3(0.0002, 0, 0);
  m.ComputeForces(l);
  EXPECT_EQ(m.contacts().stats().rebuilds, 2);
}

// ---------------------------------------------------------------- time step, scene table

TEST(ContactStability, LooseSpheresGetAStableDerivedStep) {
  Scene sc = LooseScene({Vec3(0, 0, kR)});
  sc.simulation.gravity = Vec3(0, 0, -kG);
  Simulation gear(sc, 1);
  // Damping rate (4 gamma_n + gamma_n^g) / m bounds c dt <= 0.1 for Gear.
  const double rate = (4 * 5e4 + 1e5) / kMass;
  EXPECT_LT(RelErr(gear.dt(), 0.1 / rate), 1e-12);
  EXPECT_EQ(gear.stability().mode, StabilityMode::kContactDamping);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  Simulation verlet(sc, 1);
  EXPECT_LT(RelErr(verlet.dt(), 1.0 / rate), 1e-12);
}

TEST(ContactScene, TableDefaultsAndSwitches) {
  const std::string base = "[simulation]\nt_end = 1.0\n";
  const std::string sphere = "[[node]]\nid = 1\nx = [0, 0, 1]\nradius = 0.1\nmass = 1.0\n";
  // Loose spheres: on by default.
  Scene a = ParseScene(base + sphere, "a.toml");
  EXPECT_TRUE(a.contact.enabled);
  EXPECT_EQ(a.contact.sphere_sphere.Y, 1e7);
  EXPECT_EQ(a.contact.sphere_ground.gamma_w, 100);
  // A frame: off unless the table is there.
  EXPECT_FALSE(ParseScene(base + "[frame]\ncells = [1, 1, 1]\n", "f.toml").contact.enabled);
  Scene f = ParseScene(base +
                           "[frame]\ncells = [1, 1, 1]\n[contact]\nY = 2e7\nmu_ground = 0.6\n"
                           "ground = false\nskin = 0.01\n",
                       "f.toml");
  EXPECT_TRUE(f.contact.enabled);
  EXPECT_FALSE(f.contact.ground);
  EXPECT_EQ(f.contact.sphere_sphere.Y, 2e7);
  EXPECT_EQ(f.contact.sphere_ground.mu, 0.6);
  EXPECT_EQ(f.contact.skin, 0.01);
  EXPECT_FALSE(
      ParseScene(base + sphere + "[contact]\nenabled = false\n", "a.toml").contact.enabled);
}

void ExpectError(const std::string& text, const std::string& message) {
  try {
    ParseScene(text, "bad.toml");
    ADD_FAILURE() << "no error for " << text;
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), message);
  }
}

TEST(ContactScene, StrictValidation) {
  const std::string base =
      "[simulation]\nt_end = 1.0\n[[node]]\nid = 1\nx = [0, 0, 1]\nradius = 0.1\nmass = 1.0\n"
      "[contact]\n";
  ExpectError(base + "gama_n = 1.0\n",
              "bad.toml: key 'contact.gama_n': value '1.0': unknown key; did you mean "
              "'gamma_n'? (allowed here: enabled, ground, Y, gamma_n, mu, gamma_t, gamma_w, "
              "Y_ground, gamma_n_ground, mu_ground, gamma_t_ground, gamma_w_ground, skin, "
              "max_overlap, friction, mu_static, mu_static_ground, tangential_stiffness, "
              "sleep_velocity, sleep_time)");
  ExpectError(base + "friction = \"sticky\"\n",
              "bad.toml: key 'contact.friction': value '\"sticky\"': expected \"viscous\" or "
              "\"spring\"");
  ExpectError(base + "mu_static = -0.5\n",
              "bad.toml: key 'contact.mu_static': value '-0.5': must be >= 0");
  ExpectError(base + "tangential_stiffness = 0\n",
              "bad.toml: key 'contact.tangential_stiffness': value '0': must be > 0");
  ExpectError(base + "Y_ground = nan\n",
              "bad.toml: key 'contact.Y_ground': value 'nan': must be finite");
  ExpectError(base + "gamma_t = -1.0\n",
              "bad.toml: key 'contact.gamma_t': value '-1.0': must be >= 0");
  ExpectError(base + "Y = 0\n", "bad.toml: key 'contact.Y': value '0': must be > 0");
  ExpectError(base + "ground = 1\n",
              "bad.toml: key 'contact.ground': value '1': expected true or false, got an "
              "integer");
  ExpectError(base + "max_overlap = 2.0\n",
              "bad.toml: key 'contact.max_overlap': value '2.0': must be in (0, 1]");
}

// Every key of kContactKeys is read under its name: a number that is not finite, a switch that
// is not true or false and a name of none of an enum's values are refused with the key.
TEST(ContactScene, EveryKeyOfTheTableIsReadUnderItsName) {
  const std::string base =
      "[simulation]\nt_end = 1.0\n[[node]]\nid = 1\nx = [0, 0, 1]\nradius = 0.1\nmass = 1.0\n"
      "[contact]\n";
  int keys = 0;
  ContactOptions c;
  ForEachContactKey(c, [&](const std::string& key, OptionRule, auto& value, auto&...) {
    ++keys;
    using T = std::remove_reference_t<decltype(value)>;
    const std::string where = "bad.toml: key 'contact." + key + "': value ";
    if constexpr (std::is_same_v<T, bool>) {
      ExpectError(base + key + " = 1\n", where + "'1': expected true or false, got an integer");
    } else if constexpr (std::is_same_v<T, double>) {
      ExpectError(base + key + " = nan\n", where + "'nan': must be finite");
    } else {
      const std::string names =
          std::string("\"") + ToString(T{}) + "\" or \"" + ToString(static_cast<T>(1)) + "\"";
      ExpectError(base + key + " = \"none\"\n", where + "'\"none\"': expected " + names);
    }
  });
  EXPECT_GE(keys, 20);
}

TEST(ContactScene, SleepKeysAreValidated) {
  const std::string base =
      "[simulation]\nt_end = 1.0\nintegrator = \"verlet\"\n[[node]]\nid = 1\nx = [0, 0, 1]\n"
      "radius = 0.1\nmass = 1.0\n[contact]\n";
  const Scene ok = ParseScene(base + "sleep_velocity = 1e-3\nsleep_time = 0.2\n", "ok.toml");
  EXPECT_EQ(ok.contact.sleep_velocity, 1e-3);
  EXPECT_EQ(ok.contact.sleep_time, 0.2);
  EXPECT_EQ(ParseScene(base, "ok.toml").contact.sleep_velocity, 0.0);  // off by default
  ExpectError(base + "sleep_velocity = -1.0\n",
              "bad.toml: key 'contact.sleep_velocity': value '-1.0': must be >= 0");
  ExpectError(base + "sleep_time = 0\n",
              "bad.toml: key 'contact.sleep_time': value '0': must be > 0");
  const std::string gear =
      "[simulation]\nt_end = 1.0\nintegrator = \"gear5\"\n[[node]]\nid = 1\nx = [0, 0, 1]\n"
      "radius = 0.1\nmass = 1.0\n[contact]\nsleep_velocity = 1e-3\n";
  ExpectError(gear,
              "bad.toml: key 'contact.sleep_velocity': value '0.001': sleeping needs "
              "simulation.integrator = \"verlet\"");
}

TEST(ContactScene, ModelRejectsBadCoefficientsFromCode) {
  Scene sc = LooseScene({Vec3(0, 0, 1)});
  sc.contact.sphere_ground.gamma_n = -1;
  EXPECT_THROW(Model m(sc), InputError);
}

}  // namespace
}  // namespace rubble
