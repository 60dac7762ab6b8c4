// Scene overrides (--set), rotational-inertia scaling, the relative rest rule and the
// ensemble perturbation: the options the speed-accuracy study and the sweeps are made of.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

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

TEST(SceneOverrides, SetNumbersStringsArraysAndNewTables) {
  const std::string text = ApplySceneOverrides(
      kCantilever, "c.toml",
      {"simulation.t_end=0.5", "simulation.integrator=\"verlet\"", "simulation.gravity=[0,0,-1]",
       "protocol.rest_relative=0.01"},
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
      {"simulation.integrator=verlet", "--set: key 'simulation.integrator': value 'verlet': "
                                       "not a TOML value"},
      {"simulation..t_end=1", "--set: key 'simulation..t_end': value '1': empty component"},
      {"simulation.t_end.x=1", "--set: key 'simulation.t_end.x': value '1': 't_end' is not a "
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
      ApplySceneOverrides(kCantilever, "c.toml", {"section=[{name=\"bar\",b=0.1,h=0.1}]"},
                          "--set");
  const Model m1(ParseScene(stocky, "c.toml"));
  const Model m2(ParseScene(
      ApplySceneOverrides(stocky, "c.toml", {"simulation.inertia_scale=2"}, "--set"), "c.toml"));
  const double r = 0.05, m = 1.0, L = 1.0, E = 2e11, I_sec = 0.1 * 0.1 * 0.1 * 0.1 / 12;
  const double i1 = 0.4 * m * r * r;
  EXPECT_NEAR(m1.nodes().inertia[1], i1, 1e-15);
  EXPECT_NEAR(m2.nodes().inertia[1], 2 * i1, 1e-15);
  EXPECT_EQ(m2.nodes().mass[1], m);  // translation untouched
  auto row = [&](double inertia) {
    return std::sqrt(4 * E * I_sec / (L * inertia) + 6 * E * I_sec / (L * L * std::sqrt(m * inertia)));
  };
  const StabilityEstimate e1 = m1.EstimateStability(), e2 = m2.EstimateStability();
  EXPECT_EQ(e1.mode, "rotational");
  EXPECT_EQ(e2.mode, "rotational");
  EXPECT_NEAR(e1.omega_max, row(i1), 1e-9 * row(i1));
  EXPECT_NEAR(e2.omega_max, row(2 * i1), 1e-9 * row(i1));
  // Enough scaling and the translational bound sqrt(EA / (L m)) takes over.
  const Model m9(ParseScene(
      ApplySceneOverrides(stocky, "c.toml", {"simulation.inertia_scale=9"}, "--set"), "c.toml"));
  EXPECT_EQ(m9.EstimateStability().mode, "translational");
  EXPECT_NEAR(m9.EstimateStability().omega_max, std::sqrt(E * 0.01 / (L * m)), 1e-6);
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

// A frame that vibrates on after the removal with little damping never gets below 1 J in a
// second; the relative rule (KE below 1 % of its peak for rest_duration) ends it, and only
// once the kinetic energy has dropped that far.
TEST(RestRule, RelativeThresholdEndsALightlyDampedRun) {
  // One element per column: the removed column leaves no free spheres falling for ever.
  Scene sc = SmallFrame(/*n_column=*/1);
  sc.plasticity.enabled = false;  // an elastic frame that swings after the removal
  sc.simulation.global_damping = 5;  // [1/s]: the kinetic energy decays like exp(-10 t)
  sc.protocol.rest_kinetic_energy = 1e-9;  // unreachable in a second
  sc.protocol.rest_duration = 0.02;
  {
    Simulation sim(sc, 1);
    const RunResult r = RunToEnd(sim, 1.0);
    ASSERT_EQ(r.exit_code, 0) << r.status;
    EXPECT_EQ(r.end_phase, "t_end");
  }
  sc.protocol.rest_relative = 0.2;
  Simulation sim(sc, 1);
  const RunResult r = RunToEnd(sim, 1.0);
  ASSERT_EQ(r.exit_code, 0) << r.status;
  EXPECT_EQ(r.end_phase, "rest");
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
    const RunResult r = RunToEnd(sim, 0.0);  // nothing but set-up
    (void)r;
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
