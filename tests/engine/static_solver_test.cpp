// The static equilibrium solver (static_solver.hpp): closed forms, agreement with dynamic
// relaxation, plasticity, failure, and the [protocol] integration.
#include "rubble/engine/static_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "engine/test_scenes.hpp"
#include "rubble/engine/frame.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

// Cantilever along x, clamped at x = 0, tip load -P z.
Scene Cantilever(int n, double length, double a, double p) {
  Scene sc = test::LineScene(n, length, a);
  LoadRecord l;
  l.node = n;
  l.force = Vec3(0, 0, -p);
  sc.loads.push_back(l);
  return sc;
}

TEST(StaticSolver, ElasticCantileverTipDeflectionAndRotation) {
  constexpr double kTol = 1e-6;  // relative; geometric nonlinearity is O((w/L)^2) = 1e-10
  const double length = 4, a = 0.3;
  const double ei = 30e9 * a * a * a * a / 12;
  const double p = 3 * ei * 4e-5 / (length * length * length);  // tip deflection 1e-5 L
  for (int n : {1, 4, 10}) {
    Model model(Cantilever(n, length, a, p));
    StaticSolver solver;
    const StaticResult r = solver.Solve(model);
    ASSERT_TRUE(r.converged) << r.message;
    std::printf("n = %d: %d iterations, residual %.3g\n", n, r.iterations, r.residual);
    const Vec3 tip = model.nodes().x[n] - Vec3(length, 0, 0);
    const Vec3 rot = RotationVectorFromQuat(model.nodes().q[n]);
    const double w = p * length * length * length / (3 * ei);
    const double theta = p * length * length / (2 * ei);
    EXPECT_NEAR(-tip.z(), w, kTol * w) << n << " elements";
    EXPECT_NEAR(rot.y(), theta, kTol * theta) << n << " elements";
  }
}

// Asked for a residual below its round-off floor (coordinates carry ~1e-16 |x|, which stiff
// axial springs turn into forces), Newton stops once the residual no longer falls and lies
// below floor_tolerance: a slender cantilever, whose soft bending modes turn that noise into
// increments far above the coordinates' ulps, converges to the closed form instead of
// stalling until the load steps run out.
// Largest |a_i - b_i| over two sets of vectors, and the largest |b_i|.
template <typename F>
std::pair<double, double> MaxDifference(std::size_t n, F pair) {
  double diff = 0, scale = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto [a, b] = pair(i);
    diff = std::max(diff, (a - b).norm());
    scale = std::max(scale, b.norm());
  }
  return {diff, scale};
}

// Dynamic relaxation of `sim` with global damping c until the kinetic energy stays below
// `rest` for 2000 steps (or t_max).
void RelaxDynamically(Simulation& sim, double c, double rest, double t_max) {
  sim.model().set_global_damping(c);
  int quiet = 0;
  while (sim.time() < t_max && quiet < 10) {
    sim.Advance(200);
    quiet = sim.model().KineticEnergy() < rest ? quiet + 1 : 0;
  }
  ASSERT_LT(sim.time(), t_max) << "dynamic relaxation did not come to rest";
}

// Displacements and element end moments of two models of the same scene.
void ExpectSameState(const Model& a, const Model& b, const Scene& sc, double tol) {
  std::vector<Vec3> x0(sc.nodes.size());
  for (std::size_t i = 0; i < x0.size(); ++i) x0[i] = sc.nodes[i].x;
  const auto [dx, ux] = MaxDifference(a.NumNodes(), [&](std::size_t i) {
    return std::pair<Vec3, Vec3>(a.nodes().x[i] - x0[i], b.nodes().x[i] - x0[i]);
  });
  std::printf("relative differences: displacements %.2g", dx / ux);
  EXPECT_LE(dx, tol * ux) << "displacements: max difference " << dx << " m of " << ux << " m";
  for (int end = 0; end < 2; ++end) {
    const auto [dm, um] = MaxDifference(a.NumElements(), [&](std::size_t e) {
      const BeamParams& p = a.elements()[e];
      const BeamLoads la = a.ElementLoads(e, a.nodes().x[p.n0], a.nodes().q[p.n0],
                                          a.nodes().x[p.n1], a.nodes().q[p.n1]);
      const BeamLoads lb = b.ElementLoads(e, b.nodes().x[p.n0], b.nodes().q[p.n0],
                                          b.nodes().x[p.n1], b.nodes().q[p.n1]);
      return end == 0 ? std::pair<Vec3, Vec3>(la.t0, lb.t0) : std::pair<Vec3, Vec3>(la.t1, lb.t1);
    });
    std::printf(", end %d moments %.2g%s", end, dm / um, end == 1 ? "\n" : "");
    EXPECT_LE(dm, tol * um) << "end " << end << " moments: max difference " << dm << " N m of "
                            << um << " N m";
  }
}

Scene SmallFrame(bool plastic) {
  Scene sc;
  sc.source_path = "<static>";
  FrameParams fp;
  fp.cells_x = 2;
  fp.cells_y = 1;
  fp.storeys = 1;
  fp.n_column = 3;
  fp.n_beam = 4;
  GenerateFrame(fp, sc);
  sc.plasticity.enabled = plastic;
  return sc;
}

// Asked for a residual below its round-off floor (coordinates carry ~1e-16 |x|, which stiff
// axial springs turn into forces), Newton ends converged at that floor, in one load step, once
// the increment is at round-off or the residual no longer falls (static_solver.cpp): the
// cantilever keeps its closed form, the frame its state at the default tolerance.
TEST(StaticSolver, ResidualAtItsRoundOffFloorEndsNewton) {
  constexpr double kTol = 1e-6;  // relative, as ElasticCantileverTipDeflectionAndRotation
  StaticOptions floor_only;
  floor_only.tolerance = 1e-15;  // unreachable: only the floor rules can end Newton
  const double length = 4, a = 0.3, ei = 30e9 * a * a * a * a / 12;
  const double p = 3 * ei * 4e-5 / (length * length * length);  // tip deflection 1e-5 L
  const double w = p * length * length * length / (3 * ei);
  for (int n : {10, 20, 40}) {
    Model model(Cantilever(n, length, a, p));
    const StaticResult r = StaticSolver(floor_only).Solve(model);
    std::printf("cantilever, n = %d: %d iterations, residual %.3g\n", n, r.iterations, r.residual);
    ASSERT_TRUE(r.converged) << n << ": " << r.message;
    EXPECT_EQ(r.load_steps, 1) << n;
    EXPECT_LE(r.residual, floor_only.floor_tolerance) << n;
    EXPECT_NEAR(-model.nodes().x[n].z(), w, kTol * w) << n << " elements";
  }
  const Scene sc = SmallFrame(false);
  Model at_floor(sc), at_default(sc);
  const StaticResult r = StaticSolver(floor_only).Solve(at_floor);
  ASSERT_TRUE(r.converged) << r.message;
  EXPECT_EQ(r.load_steps, 1);
  ASSERT_TRUE(StaticSolver().Solve(at_default).converged);
  ExpectSameState(at_floor, at_default, sc, 1e-6);
}

TEST(StaticSolver, ElasticFrameMatchesDynamicRelaxation) {
  constexpr double kTol = 1e-6;  // relative, displacements and end moments
  const Scene sc = SmallFrame(false);
  Model model(sc);
  StaticSolver solver;
  const StaticResult r = solver.Solve(model);
  ASSERT_TRUE(r.converged) << r.message;
  std::printf("static: %d iterations, %d load steps, residual %.3g, %.3f s\n", r.iterations,
              r.load_steps, r.residual, r.wall_s);
  Simulation sim(sc, 1);
  RelaxDynamically(sim, 40, 1e-16, 5.0);
  std::printf("dynamic: at rest at t = %.3f s (%lld steps)\n", sim.time(),
              static_cast<long long>(sim.steps()));
  ExpectSameState(model, sim.model(), sc, kTol);
}

// A beam clamped at both ends under equal loads P at its interior nodes (a uniform load): the
// ends yield first (M = w L^2 / 12 for a uniform load), the mechanism forms at 4/3 of that.
Scene ClampedBeam(double p, bool failure, double beta) {
  Scene sc = test::LineScene(8, 4.0, 0.3);
  sc.nodes.back().support = Support::kClamped;
  sc.sections[0].rho_s = 0.01;
  sc.plasticity.enabled = true;
  sc.plasticity.beta = beta;
  sc.plasticity.failure = failure;
  for (int i = 1; i < 8; ++i) {
    LoadRecord l;
    l.node = i;
    l.force = Vec3(0, 0, -p);
    sc.loads.push_back(l);
  }
  return sc;
}

// The load P at which the clamped ends of ClampedBeam start to yield (elastic solution scaled).
double FirstYieldLoad() {
  const double p0 = 1000;
  Model model(ClampedBeam(p0, true, 0.2));
  StaticSolver solver;
  EXPECT_TRUE(solver.Solve(model).converged);
  EXPECT_EQ(model.NumPlasticised(), 0u);
  const BeamParams& b = model.elements()[0];
  const BeamLoads l = model.ElementLoads(0, model.nodes().x[b.n0], model.nodes().q[b.n0],
                                         model.nodes().x[b.n1], model.nodes().q[b.n1]);
  const Section sec = ClampedBeam(p0, true, 0.2).sections[0];
  const double yield_moment = sec.t_s * sec.rho_s * sec.A * Material().f_y * sec.h;
  return p0 * yield_moment / l.t0.norm();
}

TEST(StaticSolver, PlasticClampedBeamMatchesDynamicRelaxation) {
  // Plastic states depend on the path. Here both paths are monotonic: the static solve in one
  // load step, the dynamic run creeping to rest under heavy (overdamped, c = 5000 1/s) damping
  // with the loads on at once, and the beam's two yielding ends reach the same plastic
  // rotations (measured difference 4e-8 relative). An underdamped relaxation overshoots and
  // yields further; it would differ by the plastic rotation of the overshoot.
  constexpr double kTol = 1e-6;
  const double p = 1.15 * FirstYieldLoad();
  const Scene sc = ClampedBeam(p, true, 0.2);
  Model model(sc);
  StaticSolver solver;
  const StaticResult r = solver.Solve(model);
  ASSERT_TRUE(r.converged) << r.message;
  std::printf("static: %d iterations, %d load steps, residual %.3g, %zu plasticised\n",
              r.iterations, r.load_steps, r.residual, model.NumPlasticised());
  EXPECT_GT(model.NumPlasticised(), 0u);
  EXPECT_TRUE(model.failures().empty());
  Simulation sim(sc, 1);
  RelaxDynamically(sim, 5000, 1e-16, 5.0);
  EXPECT_EQ(sim.model().NumPlasticised(), model.NumPlasticised());
  ExpectSameState(model, sim.model(), sc, kTol);
}

RunResult RunProtocol(Scene sc) {
  sc.protocol.enabled = true;
  sc.protocol.equilibrium = EquilibriumMethod::kStatic;
  sc.simulation.t_end = 0.01;
  Simulation sim(sc, 1);
  RunControl control;
  control.t_end = sc.simulation.t_end;
  control.output_interval = 0.005;
  return RunSimulation(sim, nullptr, control);
}

TEST(StaticSolver, ProtocolReportsTheStaticEquilibrium) {
  const RunResult r = RunProtocol(ClampedBeam(1.15 * FirstYieldLoad(), true, 0.2));
  EXPECT_EQ(r.exit_code, 0) << r.status;
  EXPECT_TRUE(r.equilibrium_converged);
  EXPECT_EQ(r.equilibrium_time, 0.0);
  EXPECT_EQ(r.service_status, ServiceStatus::kPlasticised);
  ASSERT_TRUE(r.static_equilibrium.has_value());
  EXPECT_TRUE(r.static_equilibrium->converged);
}

TEST(StaticSolver, TinyCapacityIsAServiceFailure) {
  const RunResult r = RunProtocol(ClampedBeam(1.15 * FirstYieldLoad(), true, 1e-4));
  EXPECT_EQ(r.end_phase, EndPhase::kServiceFailure);
  EXPECT_EQ(r.service_status, ServiceStatus::kFailed);
  EXPECT_GT(r.failed_elements, 0u);
  EXPECT_EQ(r.exit_code, 0);
}

TEST(StaticSolver, MechanismHasNoEquilibrium) {
  // Twice the collapse load without the failure rule: the plastic mechanism carries nothing.
  Scene sc = ClampedBeam(2 * 4.0 / 3 * FirstYieldLoad(), false, 0.2);
  sc.protocol.static_fallback = false;  // stop instead of relaxing dynamically
  const RunResult r = RunProtocol(sc);
  EXPECT_EQ(r.end_phase, EndPhase::kNoEquilibrium);
  EXPECT_EQ(r.service_status, ServiceStatus::kNotConverged);
  EXPECT_FALSE(r.equilibrium_converged);
  EXPECT_TRUE(std::isnan(r.equilibrium_time));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.steps, 0);
}

// By default a static solve that finds no equilibrium hands over to dynamic relaxation from
// its last converged load step: the mechanism then moves (it is not at rest by the end).
TEST(StaticSolver, NoEquilibriumFallsBackToDynamicRelaxation) {
  const RunResult r = RunProtocol(ClampedBeam(2 * 4.0 / 3 * FirstYieldLoad(), false, 0.2));
  ASSERT_TRUE(r.static_equilibrium.has_value());
  EXPECT_FALSE(r.static_equilibrium->converged);
  EXPECT_NE(r.end_phase, EndPhase::kNoEquilibrium);
  EXPECT_GT(r.steps, 0);
  EXPECT_EQ(r.exit_code, 0) << r.status;
}

// Asked for the first yield (static_stop_at_yield), a solve never hands over to dynamic
// relaxation: at every load, from below the first yield to twice the plastic collapse load,
// it ends converged and elastic below the first yield load, or at a yield above it.
TEST(StaticSolver, StopAtYieldDecidesEveryLoadStatically) {
  const double first_yield = FirstYieldLoad();
  for (const double factor : {0.9, 1.1, 4.0 / 3, 2 * 4.0 / 3, 4.0}) {
    Scene sc = ClampedBeam(factor * first_yield, false, 0.2);
    Model model(sc);
    StaticOptions options;
    options.stop_at_yield = true;
    StaticSolver solver(options);
    const StaticResult r = solver.Solve(model);
    std::printf("P / P_y = %.3f: converged %d, yielded %d, %d load steps: %s\n", factor,
                r.converged, r.element_yielded, r.load_steps, r.message.c_str());
    if (factor < 1) {
      EXPECT_TRUE(r.converged) << factor << ": " << r.message;
      EXPECT_FALSE(r.element_yielded) << factor;
    } else {
      EXPECT_TRUE(r.element_yielded) << factor << ": " << r.message;
      EXPECT_FALSE(r.converged) << factor;
      EXPECT_TRUE(model.failures().empty()) << factor;
    }
  }
}

TEST(StaticSolver, BadEquilibriumValueIsAnInputError) {
  try {
    ParseScene(
        "[simulation]\nt_end = 1\n[frame]\ncells = [1, 1, 1]\n[protocol]\nequilibrium = "
        "\"quasi\"\n",
        "bad.toml");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "bad.toml: key 'protocol.equilibrium': value '\"quasi\"': expected \"static\" or "
              "\"dynamic\"");
  }
  EXPECT_EQ(
      ParseScene("[simulation]\nt_end = 1\n[frame]\ncells = [1, 1, 1]\n[protocol]\n", "ok.toml")
          .protocol.equilibrium,
      EquilibriumMethod::kDynamic);  // the default
  EXPECT_EQ(ParseScene("[simulation]\nt_end = 1\n[frame]\ncells = [1, 1, "
                       "1]\n[protocol]\nequilibrium = \"dynamic\"\n",
                       "ok.toml")
                .protocol.equilibrium,
            EquilibriumMethod::kDynamic);
}

}  // namespace
}  // namespace rubble
