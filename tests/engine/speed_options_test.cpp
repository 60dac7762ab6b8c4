// Scene overrides (--set), rotational-inertia scaling, the relative rest rule and the
// ensemble perturbation: the options the speed-accuracy study and the sweeps are made of.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

const std::string kCantilever = R"(
[simulation]
t_end = 0.01   # s
dt = 1e-6

[[material]]
name = "steel"
E = 2e11
G = 8e10
density = 7800

[[section]]
name = "bar"
b = 0.01
h = 0.01

[[node]]
id = 0
x = [0, 0, 0]
fixed = "clamped"
[[node]]
id = 1
x = [1, 0, 0]
mass = 1.0
radius = 0.05

[[element]]
nodes = [0, 1]
material = "steel"
section = "bar"
)";

// The InputError message of kCantilever with the override `item`, which must fail validation
// ("" and a test failure if it does not).
std::string ValidationError(const std::string& item) {
  try {
    ParseScene(ApplySceneOverrides(kCantilever, "c.toml", {item}, "--set"), "c.toml");
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << item << ": no InputError";
  return "";
}

TEST(SceneOverrides, SetNumbersStringsArraysAndNewTables) {
  const std::string text =
      ApplySceneOverrides(kCantilever, "c.toml",
                          {"simulation.t_end=0.5", "simulation.integrator=\"verlet\"",
                           "simulation.gravity=[0,0,-1]", "protocol.rest_relative=0.01"},
                          "--set");
  const Scene s = ParseScene(text, "c.toml");
  EXPECT_EQ(s.simulation.t_end, 0.5);
  EXPECT_EQ(s.simulation.integrator, IntegratorKind::kVerlet);
  EXPECT_EQ(s.simulation.gravity.z(), -1.0);
  EXPECT_TRUE(s.protocol.enabled);  // the [protocol] table was created
  EXPECT_EQ(s.protocol.rest_relative, 0.01);
  EXPECT_EQ(s.simulation.dt.value(), 1e-6);  // untouched keys keep their values
  // The scene text stored in the run file is the effective one.
  EXPECT_NE(text.find("integrator = 'verlet'"), std::string::npos) << text;
  // No overrides: the text as it was, comments included.
  EXPECT_EQ(ApplySceneOverrides(kCantilever, "c.toml", {}, "--set"), kCantilever);
}

TEST(SceneOverrides, BadOverridesGiveOneLineNamingTheKey) {
  struct Case {
    std::string item, head;
  };
  const std::vector<Case> cases = {
      {"simulation.t_end", "--set: key 'simulation.t_end': value '': expected KEY=VALUE"},
      {"=3", "--set: key '': value '3': expected KEY=VALUE"},
      {"simulation.integrator=verlet",
       "--set: key 'simulation.integrator': value 'verlet': "
       "not a TOML value"},
      {"simulation..t_end=1", "--set: key 'simulation..t_end': value '1': empty component"},
      {"simulation.t_end.x=1",
       "--set: key 'simulation.t_end.x': value '1': 't_end' is not a "
       "table"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.item);
    try {
      ApplySceneOverrides(kCantilever, "c.toml", {c.item}, "--set");
      ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_EQ(message.rfind(c.head, 0), 0u) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
  }
  // A misspelt key passes the override and fails validation, naming the key.
  const std::string text =
      ApplySceneOverrides(kCantilever, "c.toml", {"simulation.t_edn=1"}, "--set");
  try {
    ParseScene(text, "c.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("simulation.t_edn"), std::string::npos) << e.what();
  }
  // A value out of range fails validation as if written in the file.
  EXPECT_THROW(ParseScene(ApplySceneOverrides(kCantilever, "c.toml",
                                              {"simulation.inertia_scale=0.5"}, "--set"),
                          "c.toml"),
               InputError);
}

// The Gershgorin row of the tip's rotation of a clamped-free element (translation and
// rotation of the tip free, the root clamped) is omega^2 = 4EI/(L I) + 6EI/(L^2 sqrt(m I)):
// the rotational bound falls with the inertia as that closed form says, the translational
// one (EA/(L m) here) not at all.
TEST(InertiaScale, ScalesTheSphereInertiaAndTheRotationalLimit) {
  const std::string stocky =
      ApplySceneOverrides(kCantilever, "c.toml", {"section=[{name=\"bar\",b=0.1,h=0.1}]"}, "--set");
  const Model m1(ParseScene(stocky, "c.toml"));
  const Model m2(ParseScene(
      ApplySceneOverrides(stocky, "c.toml", {"simulation.inertia_scale=2"}, "--set"), "c.toml"));
  const double r = 0.05, m = 1.0, L = 1.0, E = 2e11, I_sec = 0.1 * 0.1 * 0.1 * 0.1 / 12;
  const double i1 = 0.4 * m * r * r;
  EXPECT_NEAR(m1.nodes().inertia[1], i1, 1e-15);
  EXPECT_NEAR(m2.nodes().inertia[1], 2 * i1, 1e-15);
  EXPECT_EQ(m2.nodes().mass[1], m);  // translation untouched
  auto row = [&](double inertia) {
    return std::sqrt(4 * E * I_sec / (L * inertia) +
                     6 * E * I_sec / (L * L * std::sqrt(m * inertia)));
  };
  const StabilityEstimate e1 = m1.EstimateStability(), e2 = m2.EstimateStability();
  EXPECT_EQ(e1.mode, StabilityMode::kRotational);
  EXPECT_EQ(e2.mode, StabilityMode::kRotational);
  EXPECT_NEAR(e1.omega_max, row(i1), 1e-9 * row(i1));
  EXPECT_NEAR(e2.omega_max, row(2 * i1), 1e-9 * row(i1));
  // Enough scaling and the translational bound sqrt(EA / (L m)) takes over.
  const Model m9(ParseScene(
      ApplySceneOverrides(stocky, "c.toml", {"simulation.inertia_scale=9"}, "--set"), "c.toml"));
  EXPECT_EQ(m9.EstimateStability().mode, StabilityMode::kTranslational);
  EXPECT_NEAR(m9.EstimateStability().omega_max, std::sqrt(E * 0.01 / (L * m)), 1e-6);
}

// inertia_scale = "auto" scales the stocky cantilever's tip inertia just until its rotational
// row (closed form above) falls to the translational one, max(EA / (L m), 12EI/(L^3 m) +
// 6EI/(L^2 sqrt(m I))): the factor that solves that equation, found here by its own
// bisection on the closed forms, to 1e-3; a slender bar whose top mode is translational
// keeps its inertia (factor 1); a string other than "auto" is a one-line error.
TEST(InertiaScale, AutoScalesOnlyAsFarAsTheRotationalModesBoundDt) {
  const std::string stocky =
      ApplySceneOverrides(kCantilever, "c.toml", {"section=[{name=\"bar\",b=0.1,h=0.1}]"}, "--set");
  const Model automatic(ParseScene(
      ApplySceneOverrides(stocky, "c.toml", {"simulation.inertia_scale=\"auto\""}, "--set"),
      "c.toml"));
  const double r = 0.05, m = 1.0, L = 1.0, E = 2e11, I_sec = 0.1 * 0.1 * 0.1 * 0.1 / 12;
  // (The torsion row GJ/L / I is below the bending one for this square section.)
  const double i1 = 0.4 * m * r * r;
  auto excess = [&](double scale) {
    const double inertia = scale * i1;
    const double coupling = 6 * E * I_sec / (L * L * std::sqrt(m * inertia));
    const double rot = 4 * E * I_sec / (L * inertia) + coupling;
    const double trans = std::max(E * 0.01 / (L * m), 12 * E * I_sec / (L * L * L * m) + coupling);
    return rot - trans;
  };
  ASSERT_GT(excess(1.0), 0);  // the rotational mode bounds dt at the paper's inertia
  double lo = 1, hi = 10;
  ASSERT_LT(excess(hi), 0);
  for (int k = 0; k < 60; ++k) (excess(0.5 * (lo + hi)) > 0 ? lo : hi) = 0.5 * (lo + hi);
  EXPECT_GT(lo, 1.5);  // a real factor, not the cap
  EXPECT_NEAR(automatic.inertia_scale(), lo, 1e-3 * lo);
  EXPECT_NEAR(automatic.nodes().inertia[1], automatic.inertia_scale() * i1, 1e-12 * i1);
  EXPECT_NEAR(automatic.nodes().inv_inertia[1], 1 / (automatic.inertia_scale() * i1), 1e-9 / i1);
  EXPECT_EQ(automatic.nodes().inv_inertia[0], 0.0);  // the clamped root stays clamped
  // At that factor the two rows meet: omega_max is the translational bound (the coupling term
  // included), within the bisection's tolerance.
  const StabilityEstimate est = automatic.EstimateStability();
  const double trans = std::sqrt(E * 0.01 / (L * m));
  EXPECT_NEAR(est.omega_max, trans, 1e-3 * trans);

  // The slender bar (b = h = 0.01 m): its top mode is axial at the paper's inertia.
  const Model slender(ParseScene(
      ApplySceneOverrides(kCantilever, "c.toml", {"simulation.inertia_scale=\"auto\""}, "--set"),
      "c.toml"));
  EXPECT_EQ(slender.inertia_scale(), 1.0);
  EXPECT_EQ(slender.EstimateStability().mode, StabilityMode::kTranslational);
  EXPECT_NEAR(slender.nodes().inertia[1], i1, 1e-15);

  const std::string message = ValidationError("simulation.inertia_scale=\"fast\"");
  EXPECT_NE(message.find("simulation.inertia_scale"), std::string::npos) << message;
  EXPECT_NE(message.find("fast"), std::string::npos) << message;
  EXPECT_NE(message.find("auto"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

Scene SmallFrame(int n_column = 3) {
  Scene sc;
  sc.source_path = "<speed>";
  FrameParams fp;
  fp.cells_x = 2;
  fp.cells_y = 1;
  fp.storeys = 1;
  fp.alpha = 1.0;
  fp.beta = 0.2;
  fp.n_column = n_column;
  fp.n_beam = 4;
  GenerateFrame(fp, sc);
  sc.simulation.t_end = 1.0;
  sc.simulation.output_interval = 0.05;
  sc.plasticity.enabled = true;
  sc.plasticity.beta = 0.2;
  sc.protocol.enabled = true;
  sc.protocol.relax_damping = 40;
  sc.protocol.remove = {ColumnRef{1, 0, 1}};
  return sc;
}

RunResult RunToEnd(Simulation& sim, double t_end) {
  RunControl control;
  control.t_end = t_end;
  control.output_interval = 0.05;
  return RunSimulation(sim, nullptr, control);
}

// Loose spheres' orientations (simulation.orient_loose_spheres, docs/model.md "Orientations
// of loose spheres"): spinning loose spheres fall onto a clamped cantilever's nodes off-centre
// (friction spins the beam's nodes too). By default a loose sphere's q
// stays at its initial value; with the key its q follows its spin. Positions, velocities and
// spins of every node, the element nodes' orientations and the energies are the same bit for
// bit either way: nothing in the model reads a loose sphere's orientation.
class LooseOrientations : public ::testing::TestWithParam<IntegratorKind> {};

TEST_P(LooseOrientations, AreNotIntegratedAndChangeNothingElse) {
  const auto make = [](bool orient) {
    Scene sc = test::LineScene(4, 2.0, 0.1, Vec3::UnitX(), 0.05);
    for (NodeRecord& r : sc.nodes) r.x.z() = 0.5;
    sc.simulation.gravity = Vec3(0, 0, -9.81);
    sc.simulation.integrator = GetParam();
    sc.simulation.orient_loose_spheres = orient;
    sc.contact.enabled = true;
    for (int k = 0; k < 5; ++k) {
      NodeRecord r;
      r.id = 100 + k;
      r.x = Vec3(0.5 * k + 0.02, 0.015 * (k - 2), 0.62 + 0.01 * k);  // above beam node k
      r.v = Vec3(0.1, 0, -1.5);
      r.w = Vec3(3.0 + k, -7.0, 11.0);
      r.radius = 0.05;
      r.mass = 5.0;
      sc.nodes.push_back(r);
    }
    return sc;
  };
  Simulation fixed(make(false), 1), followed(make(true), 1);
  const double t = 0.1;  // the spheres hit the beam at 0.01-0.02 s
  const auto steps = static_cast<std::int64_t>(std::ceil(t / fixed.dt()));
  ASSERT_EQ(fixed.dt(), followed.dt());
  fixed.Advance(steps);
  followed.Advance(steps);
  const NodeState &a = fixed.model().nodes(), &b = followed.model().nodes();
  ASSERT_EQ(a.oriented.size(), a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE("node " + std::to_string(i));
    ASSERT_EQ(a.x[i], b.x[i]);
    ASSERT_EQ(a.v[i], b.v[i]);
    ASSERT_EQ(a.w[i], b.w[i]);
    const bool loose = i >= 5;
    EXPECT_EQ(a.oriented[i], loose ? 0 : 1);
    if (loose) {
      EXPECT_EQ(a.q[i].coeffs(), Quat::Identity().coeffs());
      EXPECT_GT(Quat::Identity().angularDistance(b.q[i]), 0.1);  // it spun (0.23-0.70 rad here)
      EXPECT_NEAR(b.q[i].norm(), 1.0, 1e-12);
    } else {
      EXPECT_EQ(a.q[i].coeffs(), b.q[i].coeffs());
    }
  }
  // The contacts acted: the beam moves and turns, the spheres' spin changed.
  EXPECT_GT(a.v[4].norm(), 1e-3);
  EXPECT_GT(Quat::Identity().angularDistance(a.q[4]), 1e-4);
  EXPECT_GT((a.w[6] - Vec3(4.0, -7.0, 11.0)).norm(), 0.1);
  const Energies ea = fixed.model().ComputeEnergies(), eb = followed.model().ComputeEnergies();
  EXPECT_EQ(ea.kinetic, eb.kinetic);
  EXPECT_EQ(ea.elastic, eb.elastic);
  EXPECT_EQ(ea.contact_dissipated, eb.contact_dissipated);
  // The key is a boolean.
  const std::string message = ValidationError("simulation.orient_loose_spheres=1");
  EXPECT_NE(message.find("simulation.orient_loose_spheres"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  EXPECT_TRUE(ParseScene(ApplySceneOverrides(kCantilever, "c.toml",
                                             {"simulation.orient_loose_spheres=true"}, "--set"),
                         "c.toml")
                  .simulation.orient_loose_spheres);
}

INSTANTIATE_TEST_SUITE_P(Integrators, LooseOrientations,
                         ::testing::Values(IntegratorKind::kGear5, IntegratorKind::kVerlet));

// A frame that vibrates on after the removal with little damping never gets below 1 J in a
// second; the relative rule (KE below 1 % of its peak for rest_duration) ends it, and only
// once the kinetic energy has dropped that far.
TEST(RestRule, RelativeThresholdEndsALightlyDampedRun) {
  // One element per column: the removed column leaves no free spheres falling for ever.
  Scene sc = SmallFrame(/*n_column=*/1);
  sc.plasticity.enabled = false;           // an elastic frame that swings after the removal
  sc.simulation.global_damping = 5;        // [1/s]: the kinetic energy decays like exp(-10 t)
  sc.protocol.rest_kinetic_energy = 1e-9;  // unreachable in a second
  sc.protocol.rest_duration = 0.02;
  {
    Simulation sim(sc, 1);
    const RunResult r = RunToEnd(sim, 1.0);
    ASSERT_EQ(r.exit_code, 0) << r.status;
    EXPECT_EQ(r.end_phase, EndPhase::kTEnd);
  }
  sc.protocol.rest_relative = 0.2;
  Simulation sim(sc, 1);
  const RunResult r = RunToEnd(sim, 1.0);
  ASSERT_EQ(r.exit_code, 0) << r.status;
  EXPECT_EQ(r.end_phase, EndPhase::kRest);
  EXPECT_LT(r.time, 1.0);
  EXPECT_GT(r.time, r.removal_time + 0.02);  // at least rest_duration after the removal
  EXPECT_GT(r.peak_kinetic_energy, 0.0);
  EXPECT_LT(sim.model().KineticEnergy(), 0.2 * r.peak_kinetic_energy);
}

// The perturbation changes the state by its size only, deterministically for a seed.
TEST(Perturbation, SeededVelocitiesOfTheGivenSizeAtTheRemoval) {
  Scene sc = SmallFrame();
  sc.protocol.stop_at_rest = false;
  sc.protocol.perturbation = 1e-6;
  std::vector<std::vector<Vec3>> v;
  for (std::int64_t seed : {1, 1, 2}) {
    sc.protocol.seed = seed;
    Simulation sim(sc, 1);
    sim.RemoveColumns();
    v.push_back(sim.model().nodes().v);
  }
  Scene quiet = sc;
  quiet.protocol.perturbation = 0;
  Simulation ref(quiet, 1);
  ref.RemoveColumns();
  const NodeState& s = ref.model().nodes();
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double dv = (v[0][i] - s.v[i]).norm();
    if (s.inv_mass[i] > 0) {
      EXPECT_NEAR(dv, 1e-6, 1e-12) << i;
    } else {
      EXPECT_EQ(dv, 0.0) << i;
    }
    EXPECT_EQ(v[0][i], v[1][i]) << i;  // same seed, same draw
  }
  double differ = 0;
  for (std::size_t i = 0; i < s.size(); ++i) differ += (v[0][i] - v[2][i]).norm();
  EXPECT_GT(differ, 1e-7);
}

}  // namespace
}  // namespace rubble

namespace rubble {
namespace {

// ---- Stability where methods fail (the speed-accuracy issue): the largest stable dt of the
// cantilever example found by bisection, with blow-up detected by speed or energy growth.

Scene Cantilever(const std::vector<std::string>& overrides) {
  return LoadScene(std::string(RUBBLE_SOURCE_DIR) + "/examples/cantilever.toml", overrides);
}

RunResult RunCantilever(const std::string& integrator, double dt, double t_end) {
  Scene sc = Cantilever({"simulation.integrator=\"" + integrator + "\""});
  sc.simulation.dt = dt;
  Simulation sim(sc, 1);
  RunControl control;
  control.t_end = t_end;
  control.output_interval = sc.simulation.output_interval;
  return RunSimulation(sim, nullptr, control);
}

double DerivedDt(const std::string& integrator) {
  const Scene sc = Cantilever({"simulation.integrator=\"" + integrator + "\""});
  const Simulation sim(sc, 1);
  return sim.dt();
}

// Largest dt (to 2 %) whose run to t_end is not stopped as a blow-up, from a stable dt up.
double StableLimit(const std::string& integrator, double stable, double t_end) {
  double lo = stable, hi = stable;
  while (RunCantilever(integrator, hi, t_end).end_phase != EndPhase::kBlowUp) {
    lo = hi;
    hi *= 2;
  }
  while (hi / lo > 1.02) {
    const double mid = std::sqrt(lo * hi);
    (RunCantilever(integrator, mid, t_end).end_phase == EndPhase::kBlowUp ? hi : lo) = mid;
  }
  return lo;
}

class StabilityLimit : public ::testing::TestWithParam<const char*> {};

// The derived dt keeps a margin to the measured limit (Gear: 0.25 / omega_max against a
// limit near 0.6 / omega_true; Verlet: 1 / omega_max against 2 / omega_true), a dt just below
// the limit runs clean, one 30 % above it is caught.
TEST_P(StabilityLimit, DerivedDtHasAMarginAndAboveTheLimitIsCaught) {
  const std::string integrator = GetParam();
  constexpr double kTEnd = 0.25;  // [s] ~ 30 periods of the first mode
  const double derived = DerivedDt(integrator);
  const double limit = StableLimit(integrator, derived, kTEnd);
  std::printf("%s: derived dt %.4g s, measured limit %.4g s (margin %.2f)\n", integrator.c_str(),
              derived, limit, limit / derived);
  EXPECT_GE(limit / derived, integrator == "verlet" ? 1.5 : 2.0);
  EXPECT_EQ(RunCantilever(integrator, 0.95 * limit, kTEnd).exit_code, 0);
  const RunResult above = RunCantilever(integrator, 1.3 * limit, kTEnd);
  EXPECT_EQ(above.exit_code, 1);
  EXPECT_EQ(above.end_phase, EndPhase::kBlowUp);
  EXPECT_NE(above.status.find("dt = "), std::string::npos) << above.status;
  EXPECT_NE(above.status.find("stability estimate"), std::string::npos) << above.status;
  EXPECT_NE(above.status.find("mode of element"), std::string::npos) << above.status;
}

INSTANTIATE_TEST_SUITE_P(Integrators, StabilityLimit, ::testing::Values("gear5", "verlet"));

// Slow growth: at 3.4x the estimate Gear's energy grows for a long time before any speed
// reaches the speed limit; the energy watch stops the run early, keeps the frames, and
// the message says what grew.
TEST(StabilityLimit, EnergyGrowthIsCaughtBeforeTheSpeedLimit) {
  const double dt = 3.4 * DerivedDt("gear5");
  Scene sc = Cantilever({});
  sc.simulation.dt = dt;
  const std::string path = ::testing::TempDir() + "/rubble_energy_growth.h5";
  Simulation sim(sc, 1);
  RunStatic run;
  sim.FillRunStatic(run);
  RunResult r;
  {
    RunWriter writer(path, run);
    RunControl control;
    control.t_end = sc.simulation.t_end;
    control.output_interval = sc.simulation.output_interval;
    r = RunSimulation(sim, &writer, control);
    writer.Close(r.status);
  }
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.end_phase, EndPhase::kBlowUp);
  EXPECT_NE(r.status.find("total energy grew"), std::string::npos) << r.status;
  EXPECT_LT(r.time, sc.simulation.t_end);
  EXPECT_GT(r.frames, 2);
  RunReader reader(path);
  EXPECT_EQ(reader.NumFrames(), r.frames);
  // Without the energy watch the same run goes on (the speed limit is not reached as soon).
  sc.simulation.energy_tolerance = 0;
  Simulation blind(sc, 1);
  RunControl control;
  control.t_end = r.time + 0.02;
  control.output_interval = sc.simulation.output_interval;
  EXPECT_NE(RunSimulation(blind, nullptr, control).end_phase, EndPhase::kBlowUp);
  std::remove(path.c_str());
}

// A dt from 1x to 8x the derived one, on two scenes (the cantilever and a one-cell frame under
// gravity, elastic, with global damping) and both integrators: below the measured limit the run
// completes; above it (by 30 % or more) it ends as a blow-up with exit 1, never as a
// completed run; and once a run blows up, every larger dt does (issue 13, "instability caught
// early"; the limits: docs/ACCURACY.md, "Stability where methods fail").
struct DtScene {
  const char* name;
  std::string path;
  std::vector<std::string> overrides;
  double t_end;
};

RunResult RunAt(const DtScene& d, const std::string& integrator, double dt) {
  std::vector<std::string> o = d.overrides;
  o.push_back("simulation.integrator=\"" + integrator + "\"");
  Scene sc = LoadScene(d.path, o);
  sc.simulation.dt = dt;
  Simulation sim(sc, 1);
  RunControl control;
  control.t_end = d.t_end;
  control.output_interval = d.t_end / 20;
  return RunSimulation(sim, nullptr, control);
}

TEST(StabilityLimit, DtFrom1To8TimesTheDerivedOneOnTwoScenes) {
  const std::string ex = std::string(RUBBLE_SOURCE_DIR) + "/examples/";
  const std::vector<DtScene> scenes = {
      {"cantilever", ex + "cantilever.toml", {}, 0.25},
      {"frame", ex + "frame-4x4x4.toml", {"frame.cells=[1,1,1]"}, 0.03},
  };
  const double multiples[] = {1, 1.5, 2, 3, 4, 5, 6, 8};
  for (const DtScene& d : scenes) {
    for (const std::string integrator : {"gear5", "verlet"}) {
      std::vector<std::string> o = d.overrides;
      o.push_back("simulation.integrator=\"" + integrator + "\"");
      const double derived = Simulation(LoadScene(d.path, o), 1).dt();
      // The measured limit, by bisection to 2 %.
      double lo = derived, hi = derived;
      while (RunAt(d, integrator, hi).end_phase != EndPhase::kBlowUp) {
        lo = hi;
        hi *= 2;
        ASSERT_LT(hi, 100 * derived) << d.name << " " << integrator << ": never blows up";
      }
      while (hi / lo > 1.02) {
        const double mid = std::sqrt(lo * hi);
        (RunAt(d, integrator, mid).end_phase == EndPhase::kBlowUp ? hi : lo) = mid;
      }
      std::printf("%s, %s: derived dt %.4g s, limit %.4g s (%.2fx)\n", d.name, integrator.c_str(),
                  derived, lo, lo / derived);
      bool blown = false;
      for (double m : multiples) {
        const RunResult r = RunAt(d, integrator, m * derived);
        const bool blew = r.end_phase == EndPhase::kBlowUp;
        std::printf("  %.1fx: %s\n", m, blew ? "blow-up" : "completed");
        if (m * derived < 0.95 * lo) {
          EXPECT_EQ(r.exit_code, 0) << d.name << " " << integrator << " " << m << "x";
        }
        if (m * derived > 1.3 * lo) {
          EXPECT_TRUE(blew) << d.name << " " << integrator << " " << m << "x: " << r.status;
          EXPECT_EQ(r.exit_code, 1);
        }
        if (blown) {
          EXPECT_TRUE(blew) << d.name << " " << integrator << " " << m << "x";
        }
        blown = blown || blew;
      }
      EXPECT_TRUE(blown) << d.name << " " << integrator << ": 8x the derived dt ran clean";
    }
  }
}

}  // namespace
}  // namespace rubble
