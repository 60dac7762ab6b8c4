// Whole-engine physics against closed forms: statics, frequencies, buckling, energy
// conservation, integrator convergence order, free fall.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "rubble/engine/integrator.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

using test::LineScene;

constexpr double kStaticTol = 1e-3;     // relative, damped run to rest vs closed form
constexpr double kFreqTol = 1e-3;       // relative, measured vs discrete-system eigenvalue
constexpr double kTableTol = 3e-3;      // absolute on the ratio to exact, vs notes' table
constexpr double kFreeFallTol = 1e-12;  // relative

constexpr double kLength = 4.0, kSide = 0.3;

double EI() { return 30e9 * std::pow(kSide, 4) / 12.0; }

Scene CantileverScene(int n, IntegratorKind kind = IntegratorKind::kGear5) {
  Scene sc = LineScene(n, kLength, kSide);
  sc.simulation.integrator = kind;
  return sc;
}

// ---------------------------------------------------------------- statics

class CantileverStatic : public ::testing::TestWithParam<int> {};

TEST_P(CantileverStatic, TipDeflectionAndRotationMatchClosedForm) {
  const int n = GetParam();
  Scene sc = CantileverScene(n);
  const double P = 1000.0;  // [N], w/L ~ 3e-4: linear regime
  sc.loads.push_back(LoadRecord{n, Vec3(0, 0, -P), Vec3::Zero()});
  sc.simulation.global_damping = 100.0;  // ~ critical for the first mode (omega_1 ~ 50-65)
  Simulation sim(sc, 1);
  sim.Advance(static_cast<std::int64_t>(0.6 / sim.dt()));
  const NodeState& s = sim.model().nodes();
  const double w = -s.x[n].z();
  const double w_exact = P * std::pow(kLength, 3) / (3 * EI());
  const double rot = RotationVectorFromQuat(s.q[n]).y();  // +y rotation: tip slopes down
  const double rot_exact = P * kLength * kLength / (2 * EI());
  EXPECT_NEAR(w / w_exact, 1.0, kStaticTol) << "w = " << w << " exact " << w_exact;
  EXPECT_NEAR(rot / rot_exact, 1.0, kStaticTol) << "rot = " << rot << " exact " << rot_exact;
}

INSTANTIATE_TEST_SUITE_P(Elements, CantileverStatic, ::testing::Values(1, 4, 16));

// ---------------------------------------------------------------- frequencies

// Period from upward zero crossings (linear interpolation) of a sampled signal.
double MeasureOmega(Simulation& sim, int node, int axis, double t_run) {
  const std::int64_t steps = static_cast<std::int64_t>(t_run / sim.dt());
  double prev = sim.model().nodes().x[node][axis];
  std::vector<double> crossings;
  const double x_ref = 0.0;
  for (std::int64_t k = 1; k <= steps; ++k) {
    sim.Advance(1);
    const double cur = sim.model().nodes().x[node][axis] - x_ref;
    if (prev < 0 && cur >= 0) {
      crossings.push_back(sim.dt() * (k - 1 + (-prev) / (cur - prev)));
    }
    prev = cur;
  }
  EXPECT_GE(crossings.size(), 3u);
  if (crossings.size() < 2) return 0;
  const double period = (crossings.back() - crossings.front()) / (crossings.size() - 1);
  return 2 * kPi / period;
}

// Planar bending (w, slope) of the clamped line: lowest eigenpair of K v = w^2 M v, with the
// node masses and sphere rotary inertias the engine uses.
struct Mode {
  double omega;
  Eigen::VectorXd shape;  // (w_1, s_1, ..., w_n, s_n)
};

Mode LowestBendingMode(const Model& model, int n, double ei) {
  const int dofs = 2 * n;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(dofs, dofs), M = Eigen::MatrixXd::Zero(dofs, dofs);
  const double le = kLength / n;
  Eigen::Matrix4d ke;
  ke << 12, 6 * le, -12, 6 * le, 6 * le, 4 * le * le, -6 * le, 2 * le * le, -12, -6 * le, 12,
      -6 * le, 6 * le, 2 * le * le, -6 * le, 4 * le * le;
  ke *= ei / (le * le * le);
  for (int e = 0; e < n; ++e) {
    const int idx[4] = {2 * e - 2, 2 * e - 1, 2 * e, 2 * e + 1};  // node e, node e+1 (0 clamped)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (idx[a] >= 0 && idx[b] >= 0) K(idx[a], idx[b]) += ke(a, b);
  }
  for (int i = 1; i <= n; ++i) {
    M(2 * i - 2, 2 * i - 2) = model.nodes().mass[i];
    M(2 * i - 1, 2 * i - 1) = model.nodes().inertia[i];
  }
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(K, M);
  return Mode{std::sqrt(es.eigenvalues()(0)), es.eigenvectors().col(0)};
}

class CantileverFrequency : public ::testing::TestWithParam<std::pair<int, double>> {};

TEST_P(CantileverFrequency, FirstModeConvergesToLumpedMassValues) {
  const auto [n, table_ratio] = GetParam();
  Scene sc = CantileverScene(n);
  for (auto& node : sc.nodes) node.radius = 0.01;  // tiny rotary inertia, as the lumped model
  Simulation sim(sc, 1);
  const Mode mode = LowestBendingMode(sim.model(), n, EI());
  // Start in the discrete mode shape: a single-mode oscillation.
  const double amp = 1e-4 / std::abs(mode.shape(2 * n - 2));
  NodeState& s = sim.model().nodes();
  for (int i = 1; i <= n; ++i) {
    s.x[i].z() = amp * mode.shape(2 * i - 2);
    s.q[i] = QuatFromRotationVector(Vec3(0, -amp * mode.shape(2 * i - 1), 0));
  }
  sim.integrator().Restart(sim.model());
  const double omega = MeasureOmega(sim, n, 2, 5 * 2 * kPi / mode.omega);
  EXPECT_NEAR(omega / mode.omega, 1.0, kFreqTol) << n << " elements";
  const double exact =
      1.8751041 * 1.8751041 * std::sqrt(EI() / (2500 * kSide * kSide * std::pow(kLength, 4)));
  EXPECT_NEAR(omega / exact, table_ratio, kTableTol) << n << " elements";
}

// Ratios to the exact continuum value for lumped masses (shared notes, sec. 4).
INSTANTIATE_TEST_SUITE_P(Elements, CantileverFrequency,
                         ::testing::Values(std::pair{1, 0.697}, std::pair{2, 0.898},
                                           std::pair{4, 0.972}, std::pair{8, 0.993},
                                           std::pair{16, 0.998}));

TEST(BarFrequency, FixedFreeAxialModeMatchesClosedForm) {
  const int n = 16;
  Scene sc = LineScene(n, kLength, kSide);
  Simulation sim(sc, 1);
  NodeState& s = sim.model().nodes();
  const double le = kLength / n;
  for (int i = 1; i <= n; ++i) s.x[i].x() = le * i + 1e-6 * std::sin(kPi * i / (2.0 * n));
  sim.integrator().Restart(sim.model());
  const double k = 30e9 * kSide * kSide / le, m = 2500 * kSide * kSide * le;
  const double discrete = 2 * std::sqrt(k / m) * std::sin(kPi / (4.0 * n));
  const double continuum = kPi * std::sqrt(30e9 / 2500.0) / (2 * kLength);
  // Oscillation about the rest position: measure on x - rest.
  const std::int64_t steps = static_cast<std::int64_t>(5 * 2 * kPi / discrete / sim.dt());
  double prev = s.x[n].x() - kLength;
  std::vector<double> crossings;
  for (std::int64_t step = 1; step <= steps; ++step) {
    sim.Advance(1);
    const double cur = s.x[n].x() - kLength;
    if (prev < 0 && cur >= 0) crossings.push_back(sim.dt() * (step - 1 + -prev / (cur - prev)));
    prev = cur;
  }
  ASSERT_GE(crossings.size(), 3u);
  const double omega = 2 * kPi * (crossings.size() - 1) / (crossings.back() - crossings.front());
  EXPECT_NEAR(omega / discrete, 1.0, kFreqTol);
  EXPECT_NEAR(omega / continuum, 1.0, 1e-3);
}

// ---------------------------------------------------------------- buckling

// Cantilever column (K = 2) under a dead top load P, started straight but disturbed in its
// buckling shape: below P_cr the disturbance stays bounded, above it grows exponentially.
double MaxTipSway(double load_factor) {
  const int n = 8;
  const double L = 3.0, a = 0.18;
  Scene sc = LineScene(n, L, a, Vec3::UnitZ());
  const double ei = 30e9 * std::pow(a, 4) / 12.0, ea = 30e9 * a * a;
  const double p_cr = kPi * kPi * ei / (4 * L * L);
  const double P = load_factor * p_cr;
  sc.loads.push_back(LoadRecord{n, Vec3(0, 0, -P), Vec3::Zero()});
  Simulation sim(sc, 1);
  NodeState& s = sim.model().nodes();
  const double delta = 1e-4;
  for (int i = 1; i <= n; ++i) {
    const double z = L * i / n;
    s.x[i] = Vec3(delta * (1 - std::cos(kPi * z / (2 * L))), 0, z * (1 - P / ea));
    s.q[i] =
        QuatFromRotationVector(Vec3(0, delta * kPi / (2 * L) * std::sin(kPi * z / (2 * L)), 0));
  }
  sim.integrator().Restart(sim.model());
  double sway = 0;
  const std::int64_t steps = static_cast<std::int64_t>(0.6 / sim.dt());
  for (std::int64_t k = 0; k < steps; k += 50) {
    sim.Advance(50);
    sway = std::max(sway, std::abs(s.x[n].x()));
    if (sway > 0.05) break;  // clearly buckled
  }
  return sway / delta;
}

TEST(EulerBuckling, ColumnStandsBelowAndBucklesAboveCriticalLoad) {
  EXPECT_LT(MaxTipSway(0.97), 3.0);
  EXPECT_GT(MaxTipSway(1.03), 20.0);
}

// ---------------------------------------------------------------- energy

// Undamped cantilever swinging under gravity: total energy drift over ~6 periods of the first
// mode, relative to the peak kinetic energy. `dt_factor` scales the derived dt.
double EnergyDrift(IntegratorKind kind, double dt_factor) {
  Scene sc = CantileverScene(4, kind);
  sc.simulation.gravity = Vec3(0, 0, -9.81);
  sc.nodes[4].v = Vec3(0, 0.5, 0.5);
  sc.simulation.dt = Simulation(sc, 1).dt() * dt_factor;
  Simulation sim(sc, 1);
  const double e0 = sim.model().ComputeEnergies().Total();
  double drift = 0, ke_max = 0;
  const std::int64_t steps = static_cast<std::int64_t>(0.6 / sim.dt());
  for (std::int64_t k = 0; k < steps; k += 20) {
    sim.Advance(20);
    const Energies e = sim.model().ComputeEnergies();
    drift = std::max(drift, std::abs(e.Total() - e0));
    ke_max = std::max(ke_max, e.kinetic);
  }
  return drift / ke_max;
}

// Measured (see docs/PERFORMANCE.md): gear5 1.4e-4 at the derived dt, 8.5e-6 at half of it
// (slightly dissipative, converging at order ~4); verlet 4.5e-4 then 1.0e-4 (bounded, order 2).
constexpr double kGearDriftBound = 3e-4;
constexpr double kVerletDriftBound = 1e-3;

TEST(EnergyConservation, Gear5DriftIsSmallAndConvergesFast) {
  const double d1 = EnergyDrift(IntegratorKind::kGear5, 1.0);
  const double d2 = EnergyDrift(IntegratorKind::kGear5, 0.5);
  EXPECT_LT(d1, kGearDriftBound);
  EXPECT_GT(d1 / d2, 8.0) << d1 << " " << d2;
}

TEST(EnergyConservation, VerletDriftIsBoundedAndSecondOrder) {
  const double d1 = EnergyDrift(IntegratorKind::kVerlet, 1.0);
  const double d2 = EnergyDrift(IntegratorKind::kVerlet, 0.5);
  EXPECT_LT(d1, kVerletDriftBound);
  EXPECT_GT(d1 / d2, 3.0) << d1 << " " << d2;
}

// ---------------------------------------------------------------- convergence order

// Two-element cantilever, tip kicked sideways and along: smooth coupled translational and
// rotational motion. Error at T against a run with dt/32.
Vec3 TipAt(IntegratorKind kind, double dt, double t_end) {
  Scene sc = CantileverScene(2, kind);
  sc.simulation.dt = dt;
  sc.nodes[2].v = Vec3(0.01, 0.02, -0.03);
  sc.nodes[1].w = Vec3(0.001, 0.0, 0.002);
  Simulation sim(sc, 1);
  sim.Advance(std::llround(t_end / dt));
  return sim.model().nodes().x[2];
}

double MeasuredOrder(IntegratorKind kind, double dt0) {
  const double t_end = 0.02;
  const Vec3 ref = TipAt(kind, dt0 / 32, t_end);
  const double e1 = (TipAt(kind, dt0, t_end) - ref).norm();
  const double e2 = (TipAt(kind, dt0 / 2, t_end) - ref).norm();
  const double e3 = (TipAt(kind, dt0 / 4, t_end) - ref).norm();
  std::printf("%s errors: %.3e %.3e %.3e\n", kind == IntegratorKind::kGear5 ? "gear5" : "verlet",
              e1, e2, e3);
  return 0.5 * (std::log2(e1 / e2) + std::log2(e2 / e3));
}

TEST(ConvergenceOrder, VerletIsSecondOrder) {
  const double order = MeasuredOrder(IntegratorKind::kVerlet, 2e-5);
  std::printf("verlet order %.2f\n", order);
  EXPECT_NEAR(order, 2.0, 0.15);
}

TEST(ConvergenceOrder, Gear5IsHigherOrder) {
  const double order = MeasuredOrder(IntegratorKind::kGear5, 4e-5);
  std::printf("gear5 order %.2f\n", order);
  EXPECT_GT(order, 3.5);
}

// ---------------------------------------------------------------- free fall

class FreeFall : public ::testing::TestWithParam<IntegratorKind> {};

TEST_P(FreeFall, MatchesParabolaExactly) {
  Scene sc;
  sc.source_path = "<test>";
  sc.simulation.integrator = GetParam();
  sc.simulation.dt = 1e-3;
  NodeRecord r;
  r.x = Vec3(1, 2, 30);
  r.v = Vec3(3, -1, 5);
  r.radius = 0.1;
  r.mass = 2.0;
  sc.nodes.push_back(r);
  Simulation sim(sc, 1);
  sim.Advance(1000);
  const double t = sim.time();
  const Vec3 g = sc.simulation.gravity;
  const Vec3 exact = r.x + r.v * t + 0.5 * g * t * t;
  EXPECT_LT((sim.model().nodes().x[0] - exact).norm(), kFreeFallTol * exact.norm());
  EXPECT_LT((sim.model().nodes().v[0] - (r.v + g * t)).norm(), kFreeFallTol * 10 * r.v.norm());
}

INSTANTIATE_TEST_SUITE_P(Integrators, FreeFall,
                         ::testing::Values(IntegratorKind::kGear5, IntegratorKind::kVerlet));

// Velocity Verlet's first node loop in SIMD lanes: widths 2 and 4 (where the CPU has AVX) give
// every node the one-by-one result bit for bit, over ranges that do not start or end on a
// group of lanes, with held nodes (zero inverse mass), rotations beyond the per-step series
// and orientations whose norm drifted (both go one by one); also with loose spheres, whose
// orientation is not integrated.
TEST(VerletLanes, EveryWidthGivesTheOneByOneResultBitForBit) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::int64_t n = 1003;
  NodeState s;
  NodeLoads l;
  l.Resize(n);
  for (std::int64_t i = 0; i < n; ++i) {
    s.x.emplace_back(u(rng), u(rng), u(rng));
    s.v.emplace_back(u(rng), u(rng), u(rng));
    s.w.push_back(Vec3(u(rng), u(rng), u(rng)) * (i % 97 == 5 ? 5e3 : 50.0));
    Quat q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    if (i % 89 == 3) q.coeffs() *= 1.0 + 1e-6;  // drifted: the exact renormalisation
    s.q.push_back(q);
    const double m = 1.0 + u(rng) * u(rng);
    s.mass.push_back(m);
    s.inertia.push_back(0.01 * m);
    s.radius.push_back(0.1);
    s.inv_mass.push_back(i % 50 == 7 ? 0.0 : 1.0 / m);
    s.inv_inertia.push_back(i % 50 == 7 ? 0.0 : 100.0 / m);
    s.support.push_back(Support::kFree);
    l.f[i] = Vec3(u(rng), u(rng), u(rng)) * 1e3;
    l.t[i] = Vec3(u(rng), u(rng), u(rng)) * 10.0;
  }
  const double dt = 2.8e-5;
  NodeState ref = s;
  const std::int64_t begin = 3, end = n - 2;  // neither on a group of 2 or 4
  ASSERT_EQ(VerletKickDrift(ref, l, begin, end, dt, 1), 1);
  int series_exits = 0;
  for (std::int64_t i = begin; i < end; ++i) series_exits += (dt * s.w[i]).squaredNorm() >= 1e-4;
  ASSERT_GT(series_exits, 5);
  for (int width : {2, 4}) {
    NodeState lanes = s;
    const int used = VerletKickDrift(lanes, l, begin, end, dt, width);
    EXPECT_GE(used, 2);
    for (std::int64_t i = 0; i < n; ++i) {
      ASSERT_EQ(lanes.x[i], ref.x[i]) << "width " << used << ", node " << i;
      ASSERT_EQ(lanes.v[i], ref.v[i]) << "width " << used << ", node " << i;
      ASSERT_EQ(lanes.w[i], ref.w[i]) << "width " << used << ", node " << i;
      ASSERT_EQ(lanes.q[i].coeffs(), ref.q[i].coeffs()) << "width " << used << ", node " << i;
    }
  }
  EXPECT_EQ(ref.x[0], s.x[0]);  // outside the range: untouched
  EXPECT_EQ(ref.x[n - 1], s.x[n - 1]);

  // Loose spheres (NodeState::oriented 0) in runs of 1 to 40 nodes between oriented ones:
  // their q is not touched, and every width gives every node the one-by-one result; the
  // translation and spin are those of the all-oriented update above, bit for bit.
  NodeState mixed = s;
  mixed.oriented.assign(n, 1);
  for (std::int64_t i = 0, run = 1; i < n; i += 2 * run, run = run % 40 + 3) {
    for (std::int64_t k = i; k < std::min(n, i + run); ++k) mixed.oriented[k] = 0;
  }
  NodeState mixed_ref = mixed;
  ASSERT_EQ(VerletKickDrift(mixed_ref, l, begin, end, dt, 1), 1);
  std::int64_t loose = 0;
  for (std::int64_t i = begin; i < end; ++i) {
    ASSERT_EQ(mixed_ref.x[i], ref.x[i]) << "node " << i;
    ASSERT_EQ(mixed_ref.v[i], ref.v[i]) << "node " << i;
    ASSERT_EQ(mixed_ref.w[i], ref.w[i]) << "node " << i;
    const Quat& expected = mixed.oriented[i] ? ref.q[i] : s.q[i];
    ASSERT_EQ(mixed_ref.q[i].coeffs(), expected.coeffs()) << "node " << i;
    loose += mixed.oriented[i] == 0;
  }
  ASSERT_GT(loose, 100);
  for (int width : {2, 4}) {
    NodeState lanes = mixed;
    VerletKickDrift(lanes, l, begin, end, dt, width);
    for (std::int64_t i = 0; i < n; ++i) {
      ASSERT_EQ(lanes.x[i], mixed_ref.x[i]) << "width " << width << ", node " << i;
      ASSERT_EQ(lanes.v[i], mixed_ref.v[i]) << "width " << width << ", node " << i;
      ASSERT_EQ(lanes.w[i], mixed_ref.w[i]) << "width " << width << ", node " << i;
      ASSERT_EQ(lanes.q[i].coeffs(), mixed_ref.q[i].coeffs())
          << "width " << width << ", node " << i;
    }
  }
}

}  // namespace
}  // namespace rubble
