// The options structs' ranges (scene.hpp: FirstViolation, Validate, ValidateOptions): one
// owner of each rule, which the scene reader and the Simulation constructor both call.
#include <gtest/gtest.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

// A cantilever of two elements (element indices 0 and 1) as a scene file: [simulation] with
// `simulation` lines after t_end, then the structure, then `tables`.
std::string SceneText(const std::string& simulation, const std::string& tables) {
  return "[simulation]\nt_end = 0.01\n" + simulation +
         "[[material]]\nname = \"c\"\n"
         "[[section]]\nname = \"s\"\nb = 0.3\nh = 0.3\n"
         "[[node]]\nid = 0\nx = [0, 0, 0]\nfixed = \"clamped\"\n"
         "[[node]]\nid = 1\nx = [1, 0, 0]\n"
         "[[node]]\nid = 2\nx = [2, 0, 0]\n"
         "[[element]]\nnodes = [0, 1]\nmaterial = \"c\"\nsection = \"s\"\n"
         "[[element]]\nnodes = [1, 2]\nmaterial = \"c\"\nsection = \"s\"\n" +
         tables;
}

// The same cantilever built in code, from no file.
Scene CodeScene() {
  Scene scene = test::LineScene(2, 2.0, 0.3);
  scene.source_path.clear();
  scene.simulation.t_end = 0.01;
  return scene;
}

// One value out of range, written in a scene file and set in a Scene built in code.
struct OptionCase {
  const char* name;
  std::string simulation;           // [simulation] lines (SceneText)
  std::string tables;               // tables after the structure (SceneText)
  std::function<void(Scene&)> set;  // the same value, in code
  std::string key;                  // the key both messages name
  std::string written;              // the value as the file writes it
  std::string value;                // the value as the engine writes it (FormatNumber)
  std::string what;                 // the whole explanation, the same in both
};

std::vector<OptionCase> OptionCases() {
  return {
      {"dt_safety above two", "dt_safety = 2.5\n", "",
       [](Scene& s) { s.simulation.dt_safety = 2.5; }, "simulation.dt_safety", "2.5", "2.5",
       "must be in (0, 2]"},
      {"negative dt_safety", "dt_safety = -0.5\n", "",
       [](Scene& s) { s.simulation.dt_safety = -0.5; }, "simulation.dt_safety", "-0.5", "-0.5",
       "must be > 0"},
      {"zero output interval", "output_interval = 0\n", "",
       [](Scene& s) { s.simulation.output_interval = 0; }, "simulation.output_interval", "0", "0",
       "must be > 0"},
      {"nan in gravity", "gravity = [0, 0, nan]\n", "",
       [](Scene& s) { s.simulation.gravity.z() = std::nan(""); }, "simulation.gravity",
       "[0, 0, nan]", "[0, 0, nan]", "every component must be finite"},
      {"inertia scale below one", "inertia_scale = 0.5\n", "",
       [](Scene& s) { s.simulation.inertia_scale = 0.5; }, "simulation.inertia_scale", "0.5", "0.5",
       "must be >= 1 (it scales the rotational inertia up, never down)"},
      {"psi above one", "", "[plasticity]\npsi = 1.5\n",
       [](Scene& s) {
         s.plasticity.enabled = true;
         s.plasticity.psi = 1.5;
       },
       "plasticity.psi", "1.5", "1.5", "must be in (0, 1]"},
      {"negative beta", "", "[plasticity]\nbeta = -0.5\n",
       [](Scene& s) {
         s.plasticity.enabled = true;
         s.plasticity.beta = -0.5;
       },
       "plasticity.beta", "-0.5", "-0.5", "must be >= 0"},
      {"zero relax damping", "", "[protocol]\nrelax_damping = 0\n",
       [](Scene& s) {
         s.protocol.enabled = true;
         s.protocol.relax_damping = 0;
       },
       "protocol.relax_damping", "0", "0", "must be > 0"},
      {"relative rest threshold of one", "", "[protocol]\nrest_relative = 1.0\n",
       [](Scene& s) {
         s.protocol.enabled = true;
         s.protocol.rest_relative = 1.0;
       },
       "protocol.rest_relative", "1.0", "1", "must be in [0, 1)"},
      {"seed beyond an int", "", "[protocol]\nseed = 3000000000\n",
       [](Scene& s) {
         s.protocol.enabled = true;
         s.protocol.seed = 3000000000;
       },
       "protocol.seed", "3000000000", "3000000000", "integer out of range"},
      {"sequence back in time", "",
       "[protocol]\n[[protocol.sequence]]\ntime = 0.5\nelements = [0]\n"
       "[[protocol.sequence]]\ntime = 0.25\nelements = [1]\n",
       [](Scene& s) {
         s.protocol.enabled = true;
         s.protocol.sequence.resize(2);
         s.protocol.sequence[0].time = 0.5;
         s.protocol.sequence[0].elements = {0};
         s.protocol.sequence[1].time = 0.25;
         s.protocol.sequence[1].elements = {1};
       },
       "protocol.sequence[1].time", "0.25", "0.25",
       "must be later than protocol.sequence[0].time = 0.5 (groups at one time are one group)"},
      {"negative strength scatter", "", "[plasticity]\n[scatter]\nf_y = -0.5\n",
       [](Scene& s) {
         s.plasticity.enabled = s.scatter.enabled = true;
         s.scatter.cv_f_y = -0.5;
       },
       "scatter.f_y", "-0.5", "-0.5", "must be >= 0"},
      {"correlated normal scatter", "",
       "[plasticity]\n[scatter]\ndistribution = \"normal\"\ncorrelation_length = 2.0\n",
       [](Scene& s) {
         s.plasticity.enabled = s.scatter.enabled = true;
         s.scatter.distribution = ScatterDistribution::kNormal;
         s.scatter.correlation_length = 2.0;
       },
       "scatter.distribution", "\"normal\"", "\"normal\"",
       "a truncated normal is drawn per element: needs correlation_length = 0 (use "
       "\"lognormal\" for a correlated field)"},
      {"negative contact skin", "", "[contact]\nskin = -1.0\n",
       [](Scene& s) {
         s.contact.enabled = true;
         s.contact.skin = -1.0;
       },
       "contact.skin", "-1.0", "-1", "must be >= 0"},
  };
}

std::string Refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(OptionsValidate, TheBaseScenesAndTheDefaultsAreValid) {
  EXPECT_FALSE(SimulationOptions().FirstViolation());
  EXPECT_FALSE(PlasticityOptions().FirstViolation());
  EXPECT_FALSE(ProtocolOptions().FirstViolation());
  EXPECT_FALSE(ScatterOptions().FirstViolation());
  EXPECT_FALSE(ContactOptions().FirstViolation());
  EXPECT_NO_THROW(ParseScene(SceneText("", ""), "good.toml"));
  EXPECT_NO_THROW(Simulation sim(CodeScene()));
}

TEST(OptionsValidate, SceneReaderAndSimulationRefuseTheSameValueInOneLine) {
  for (const OptionCase& c : OptionCases()) {
    SCOPED_TRACE(c.name);
    EXPECT_EQ(Refusal([&] { ParseScene(SceneText(c.simulation, c.tables), "bad.toml"); }),
              "bad.toml: key '" + c.key + "': value '" + c.written + "': " + c.what);
    Scene scene = CodeScene();
    c.set(scene);
    EXPECT_EQ(Refusal([&] { Simulation sim(scene); }),
              "<scene>: key '" + c.key + "': value '" + c.value + "': " + c.what);
    scene.source_path = "code.toml";
    EXPECT_EQ(Refusal([&] { Simulation sim(scene); }),
              "code.toml: key '" + c.key + "': value '" + c.value + "': " + c.what);
  }
}

TEST(OptionsValidate, FirstViolationIsTheFirstInTheTablesOrder) {
  ProtocolOptions p;
  p.relax_damping = 0;
  p.quiet_margin = 2;
  const std::optional<OptionViolation> v = p.FirstViolation();
  ASSERT_TRUE(v);
  EXPECT_EQ(v->key, "relax_damping");
  EXPECT_EQ(v->value, "0");
  EXPECT_EQ(v->what, "must be > 0");
  EXPECT_EQ(Refusal([&] { p.Validate("x.toml"); }),
            "x.toml: key 'protocol.relax_damping': value '0': must be > 0");
  p.relax_damping = 20;
  EXPECT_EQ(Refusal([&] { p.Validate(""); }),
            "<scene>: key 'protocol.quiet_margin': value '2': must be in [0, 1)");
}

TEST(OptionsValidate, ZeroDtSafetyIsTheDefaultInCodeAndRefusedInAFile) {
  // 0 in the struct is "not given" (the integrator's default); a file gives a fraction.
  SimulationOptions s;
  s.dt_safety = 0;
  EXPECT_FALSE(s.FirstViolation());
  EXPECT_EQ(Refusal([] { ParseScene(SceneText("dt_safety = 0\n", ""), "bad.toml"); }),
            "bad.toml: key 'simulation.dt_safety': value '0': must be > 0");
  // inertia_scale = "auto": the factor is the model's, the field is not read.
  s.inertia_scale_auto = true;
  s.inertia_scale = 0.5;
  EXPECT_FALSE(s.FirstViolation());
}

}  // namespace
}  // namespace rubble
