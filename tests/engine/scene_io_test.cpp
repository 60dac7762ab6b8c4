// Scene files: every key read back, defaults filled, one-line errors for bad input, examples.
#include "rubble/engine/scene_io.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "bad_scenes.hpp"
#include "rubble/engine/frame.hpp"

namespace rubble {
namespace {

constexpr double kTol = 1e-12;

const char* kExplicitScene = R"(
[simulation]
t_end = 0.5
dt = 1e-5
dt_safety = 0.5
integrator = "verlet"
output_interval = 0.05
gravity = [0.0, -1.0, -9.0]
global_damping = 2.5

[[material]]
name = "steel"
E = 210e9
G = 80e9
density = 7850
gamma_L = 1
gamma_T = 2
gamma_B = 3
f_c = 1e6
eps_uc = 0.01
E_s = 2e11
f_y = 3.55e8
eps_us = 0.1

[[material]]
name = "default"

[[section]]
name = "rect"
b = 0.2
h = 0.4
rho_s = 0.01
t_s = 0.375

[[section]]
name = "general"
A = 0.01
Iy = 2e-5
Iz = 3e-5
J = 4e-5

[[node]]
id = 10
x = [0, 0, 0]
v = [1, 2, 3]
w = [4, 5, 6]
radius = 0.1
mass = 5
fixed = "pinned"

[[node]]
id = 20
x = [2, 0, 0]
fixed = "clamped"

[[node]]
id = 30
x = [2, 1, 0]
fixed = "free"

[[node]]  # a loose sphere
id = -4
x = [5, 5, 5]
radius = 0.2
mass = 1.5

[[element]]
nodes = [10, 20]
material = "steel"
section = "rect"
kind = "beam"

[[element]]
nodes = [30, 20]
material = "default"
section = "general"

[[load]]
node = 30
force = [0, 0, -1000]
moment = [1, 2, 3]

[[load]]
node = -4
)";

TEST(ParseScene, ReadsEveryKeyOfAnExplicitScene) {
  const Scene s = ParseScene(kExplicitScene, "explicit.toml");
  EXPECT_EQ(s.source_path, "explicit.toml");
  EXPECT_EQ(s.source_text, kExplicitScene);
  EXPECT_FALSE(s.frame.has_value());

  EXPECT_EQ(s.simulation.t_end, 0.5);
  ASSERT_TRUE(s.simulation.dt.has_value());
  EXPECT_EQ(*s.simulation.dt, 1e-5);
  EXPECT_EQ(s.simulation.dt_safety, 0.5);
  EXPECT_EQ(s.simulation.integrator, IntegratorKind::kVerlet);
  EXPECT_EQ(s.simulation.output_interval, 0.05);
  EXPECT_EQ(s.simulation.gravity, Vec3(0, -1, -9));
  EXPECT_EQ(s.simulation.global_damping, 2.5);

  ASSERT_EQ(s.materials.size(), 2u);
  const Material& m = s.materials[0];
  EXPECT_EQ(m.name, "steel");
  EXPECT_EQ(m.E, 210e9);
  EXPECT_EQ(m.G, 80e9);
  EXPECT_EQ(m.density, 7850);
  EXPECT_EQ(m.gamma_L, 1);
  EXPECT_EQ(m.gamma_T, 2);
  EXPECT_EQ(m.gamma_B, 3);
  EXPECT_EQ(m.f_c, 1e6);
  EXPECT_EQ(m.eps_uc, 0.01);
  EXPECT_EQ(m.E_s, 2e11);
  EXPECT_EQ(m.f_y, 3.55e8);
  EXPECT_EQ(m.eps_us, 0.1);
  const Material defaults;
  EXPECT_EQ(s.materials[1].name, "default");
  EXPECT_EQ(s.materials[1].E, defaults.E);
  EXPECT_EQ(s.materials[1].eps_us, defaults.eps_us);

  ASSERT_EQ(s.sections.size(), 2u);
  const Section& r = s.sections[0];
  EXPECT_EQ(r.name, "rect");
  EXPECT_EQ(r.b, 0.2);
  EXPECT_EQ(r.h, 0.4);
  EXPECT_NEAR(r.A, 0.08, kTol);
  EXPECT_NEAR(r.Iy, 0.2 * 0.064 / 12, kTol);
  EXPECT_NEAR(r.Iz, 0.4 * 0.008 / 12, kTol);
  EXPECT_EQ(r.J, RectangleTorsionConstant(0.2, 0.4));
  EXPECT_EQ(r.rho_s, 0.01);
  EXPECT_EQ(r.t_s, 0.375);
  const Section& g = s.sections[1];
  EXPECT_EQ(g.A, 0.01);
  EXPECT_EQ(g.Iy, 2e-5);
  EXPECT_EQ(g.Iz, 3e-5);
  EXPECT_EQ(g.J, 4e-5);
  EXPECT_EQ(g.b, 0.0);
  EXPECT_EQ(g.rho_s, Section{}.rho_s);
  EXPECT_EQ(g.t_s, Section{}.t_s);

  ASSERT_EQ(s.nodes.size(), 4u);
  const NodeRecord& n0 = s.nodes[0];
  EXPECT_EQ(n0.id, 10);
  EXPECT_EQ(n0.v, Vec3(1, 2, 3));
  EXPECT_EQ(n0.w, Vec3(4, 5, 6));
  EXPECT_EQ(*n0.radius, 0.1);
  EXPECT_EQ(*n0.mass, 5.0);
  EXPECT_EQ(n0.support, Support::kPinned);
  EXPECT_EQ(s.nodes[1].support, Support::kClamped);
  EXPECT_EQ(s.nodes[2].support, Support::kFree);
  EXPECT_EQ(s.nodes[2].x, Vec3(2, 1, 0));
  EXPECT_EQ(s.nodes[3].id, -4);
  EXPECT_EQ(*s.nodes[3].radius, 0.2);
  EXPECT_EQ(*s.nodes[3].mass, 1.5);
  EXPECT_EQ(s.nodes[3].kind, MemberKind::kNone);

  // Defaults: radius 0.45 x shortest element; mass Eq. (1), half of each element.
  const double m_rect = 7850 * 0.08 * 2.0;
  const double m_general = Material{}.density * 0.01 * 1.0;
  EXPECT_NEAR(*s.nodes[1].radius, 0.45 * 1.0, kTol);
  EXPECT_NEAR(*s.nodes[1].mass, 0.5 * (m_rect + m_general), 1e-9);
  EXPECT_NEAR(*s.nodes[2].radius, 0.45 * 1.0, kTol);
  EXPECT_NEAR(*s.nodes[2].mass, 0.5 * m_general, 1e-9);

  ASSERT_EQ(s.elements.size(), 2u);
  EXPECT_EQ(s.elements[0].n0, 0);
  EXPECT_EQ(s.elements[0].n1, 1);
  EXPECT_EQ(s.elements[0].material, 0);
  EXPECT_EQ(s.elements[0].section, 0);
  EXPECT_EQ(s.elements[0].kind, MemberKind::kBeam);
  EXPECT_EQ(s.elements[1].n0, 2);  // ids translated to indices
  EXPECT_EQ(s.elements[1].n1, 1);
  EXPECT_EQ(s.elements[1].material, 1);
  EXPECT_EQ(s.elements[1].section, 1);
  EXPECT_EQ(s.elements[1].kind, MemberKind::kNone);

  ASSERT_EQ(s.loads.size(), 2u);
  EXPECT_EQ(s.loads[0].node, 2);
  EXPECT_EQ(s.loads[0].force, Vec3(0, 0, -1000));
  EXPECT_EQ(s.loads[0].moment, Vec3(1, 2, 3));
  EXPECT_EQ(s.loads[1].node, 3);
  EXPECT_EQ(s.loads[1].force, Vec3::Zero());
}

TEST(ParseScene, SimulationDefaults) {
  const Scene s = ParseScene(R"(
simulation = { t_end = 2 }
[[node]]
id = 1
x = [0, 0, 1]
radius = 0.5
mass = 1
)",
                             "");
  const SimulationOptions defaults;
  EXPECT_EQ(s.simulation.t_end, 2.0);
  EXPECT_FALSE(s.simulation.dt.has_value());
  EXPECT_EQ(s.simulation.dt_safety, defaults.dt_safety);
  EXPECT_EQ(s.simulation.integrator, IntegratorKind::kGear5);
  EXPECT_EQ(s.simulation.output_interval, defaults.output_interval);
  EXPECT_EQ(s.simulation.gravity, defaults.gravity);
  EXPECT_EQ(s.simulation.global_damping, 0.0);
  EXPECT_EQ(s.nodes[0].support, Support::kFree);
}

TEST(ParseScene, ReadsEveryFrameKey) {
  const char* text = R"(
[simulation]
t_end = 0.01
integrator = "gear5"

[frame]
cells = [2, 1, 3]
L = 5.0
H = 3.5
alpha = 0.9
beta = 0.2
lambda_c = 0.11
lambda_b = 0.12
lambda_s = 0.03
delta_c = 0.9
delta_b = 0.7
rho_c = 0.02
rho_b = 0.006
rho_s = 0.013
dead_load = 300
live_load = 700
n_column = 6
n_beam = 8

[frame.concrete]
E = 31e9
G = 14e9
density = 2400
gamma_L = 90
gamma_T = 2
gamma_B = 11
f_c = 25e6
eps_uc = 0.003
E_s = 210e9
f_y = 450e6
eps_us = 0.06

[[load]]
node = 0
force = [1, 0, 0]
)";
  const Scene s = ParseScene(text, "frame.toml");
  ASSERT_TRUE(s.frame.has_value());
  const FrameParams& p = *s.frame;
  EXPECT_EQ(p.cells_x, 2);
  EXPECT_EQ(p.cells_y, 1);
  EXPECT_EQ(p.storeys, 3);
  EXPECT_EQ(p.L, 5.0);
  EXPECT_EQ(p.H, 3.5);
  EXPECT_EQ(p.alpha, 0.9);
  EXPECT_EQ(p.beta, 0.2);
  EXPECT_EQ(p.lambda_c, 0.11);
  EXPECT_EQ(p.lambda_b, 0.12);
  EXPECT_EQ(p.lambda_s, 0.03);
  EXPECT_EQ(p.delta_c, 0.9);
  EXPECT_EQ(p.delta_b, 0.7);
  EXPECT_EQ(p.rho_c, 0.02);
  EXPECT_EQ(p.rho_b, 0.006);
  EXPECT_EQ(p.rho_s, 0.013);
  EXPECT_EQ(p.dead_load, 300);
  EXPECT_EQ(p.live_load, 700);
  EXPECT_EQ(p.n_column, 6);
  EXPECT_EQ(p.n_beam, 8);
  const Material& c = p.concrete;
  EXPECT_EQ(c.E, 31e9);
  EXPECT_EQ(c.G, 14e9);
  EXPECT_EQ(c.density, 2400);
  EXPECT_EQ(c.gamma_L, 90);
  EXPECT_EQ(c.gamma_T, 2);
  EXPECT_EQ(c.gamma_B, 11);
  EXPECT_EQ(c.f_c, 25e6);
  EXPECT_EQ(c.eps_uc, 0.003);
  EXPECT_EQ(c.E_s, 210e9);
  EXPECT_EQ(c.f_y, 450e6);
  EXPECT_EQ(c.eps_us, 0.06);
  EXPECT_EQ(s.materials.at(0).E, 31e9);

  Scene expected;
  GenerateFrame(p, expected);
  EXPECT_EQ(s.nodes.size(), expected.nodes.size());
  EXPECT_EQ(s.elements.size(), expected.elements.size());
  // The live load per floor node, then the explicit load.
  ASSERT_EQ(s.loads.size(), expected.loads.size() + 1);
  EXPECT_EQ(s.loads.back().node, 0);
  EXPECT_EQ(s.loads.back().force, Vec3(1, 0, 0));
}

TEST(ParseScene, ReadsThePlasticityTable) {
  const std::string frame = "[simulation]\nt_end = 0.01\n[frame]\nbeta = 0.4\n";
  const Scene d = ParseScene(frame + "[plasticity]\n", "p.toml");
  EXPECT_TRUE(d.plasticity.enabled);
  EXPECT_EQ(d.plasticity.beta, 0.4);  // from [frame]
  EXPECT_EQ(d.plasticity.psi, 1.0);
  EXPECT_TRUE(d.plasticity.failure);
  EXPECT_FALSE(d.plasticity.rotation_resultant);  // the paper's max over ends and axes
  const Scene s = ParseScene(frame +
                                 "[plasticity]\npsi = 0.5\nfailure = false\n"
                                 "failure_rotation = \"resultant\"\n",
                             "p.toml");
  EXPECT_EQ(s.plasticity.psi, 0.5);
  EXPECT_FALSE(s.plasticity.failure);
  EXPECT_TRUE(s.plasticity.rotation_resultant);
  EXPECT_FALSE(ParseScene(frame + "[plasticity]\nfailure_rotation = \"max\"\n", "p.toml")
                   .plasticity.rotation_resultant);
  EXPECT_EQ(d.plasticity.rotation_threshold, RotationThreshold::kTable);  // the paper's table
  EXPECT_EQ(ParseScene(frame + "[plasticity]\nrotation_threshold = \"exact\"\n", "p.toml")
                .plasticity.rotation_threshold,
            RotationThreshold::kExact);
  EXPECT_EQ(d.frame->slab_mass, SlabMass::kPortions);
  EXPECT_EQ(ParseScene("[simulation]\nt_end = 0.01\n[frame]\nslab_mass = \"elements\"\n", "p.toml")
                .frame->slab_mass,
            SlabMass::kElements);
}

TEST(ParseScene, FrameDefaultsAreThePapers) {
  const Scene s = ParseScene("[simulation]\nt_end = 1\n[frame]\n", "f.toml");
  ASSERT_TRUE(s.frame.has_value());
  const FrameParams d;
  EXPECT_EQ(s.frame->cells_x, 4);
  EXPECT_EQ(s.frame->storeys, 4);
  EXPECT_EQ(s.frame->alpha, d.alpha);
  EXPECT_EQ(s.frame->dead_load, 285.0);
  EXPECT_EQ(s.frame->live_load, 667.0);
  EXPECT_EQ(s.frame->concrete.E, 30e9);
}

TEST(ParseScene, EnumNamesRoundTrip) {
  for (auto k : {IntegratorKind::kGear5, IntegratorKind::kVerlet}) {
    EXPECT_EQ(ParseIntegratorKind(ToString(k)), k);
  }
  for (auto k : {Support::kFree, Support::kPinned, Support::kClamped}) {
    EXPECT_EQ(ParseSupport(ToString(k)), k);
  }
  for (auto k : {MemberKind::kNone, MemberKind::kColumn, MemberKind::kBeam, MemberKind::kSlab}) {
    EXPECT_EQ(ParseMemberKind(ToString(k)), k);
  }
  EXPECT_FALSE(ParseSupport("Clamped").has_value());
  EXPECT_STREQ(ToString(IntegratorKind::kGear5), "gear5");
  EXPECT_STREQ(ToString(Support::kClamped), "clamped");
  EXPECT_STREQ(ToString(MemberKind::kSlab), "slab");
}

// ---- Bad input: one InputError line naming the file, the key and the value ---------------

const std::string kSim = "[simulation]\nt_end = 1.0\n";
const std::string kMat = "[[material]]\nname = \"c\"\n";
const std::string kSec = "[[section]]\nname = \"s\"\nb = 0.3\nh = 0.3\n";
const std::string kNodes =
    "[[node]]\nid = 0\nx = [0, 0, 0]\nfixed = \"clamped\"\n[[node]]\nid = 1\nx = [1, 0, 0]\n";
std::string Element(const std::string& nodes, const std::string& extra = "") {
  return "[[element]]\nnodes = " + nodes + "\nmaterial = \"c\"\nsection = \"s\"\n" + extra;
}
const std::string kGood = kSim + kMat + kSec + kNodes + Element("[0, 1]");

using test::BadCase;

std::vector<BadCase> BadCases() {
  return {
      {"unknown root table", "[simulaton]\nt_end = 1\n" + kMat, "simulaton", "{ t_end = 1 }",
       "did you mean 'simulation'"},
      {"unknown simulation key", "[simulation]\nt_end = 1\nt_ned = 2\n" + kNodes,
       "simulation.t_ned", "2", "unknown key"},
      {"wrong type", "[simulation]\nt_end = \"1\"\n", "simulation.t_end", "\"1\"",
       "expected a number"},
      {"t_end not positive", "[simulation]\nt_end = -1\n", "simulation.t_end", "-1", "> 0"},
      {"missing t_end", "[simulation]\ndt = 1e-5\n", "simulation.t_end", "(missing)", "missing"},
      {"missing simulation", kMat + kNodes, "simulation", "(missing)", "missing"},
      {"dt_safety above two", "[simulation]\nt_end = 1\ndt_safety = 2.5\n" + kNodes,
       "simulation.dt_safety", "2.5", "(0, 2]"},
      {"unknown integrator", "[simulation]\nt_end = 1\nintegrator = \"rk4\"\n",
       "simulation.integrator", "\"rk4\"", "gear5"},
      {"scalar gravity", "[simulation]\nt_end = 1\ngravity = 9.81\n", "simulation.gravity", "9.81",
       "3 numbers"},
      {"negative global damping", "[simulation]\nt_end = 1\nglobal_damping = -0.1\n",
       "simulation.global_damping", "-0.1", ">= 0"},
      {"nan in a node position", kSim + "[[node]]\nid = 0\nx = [1, nan, 0]\nradius = 1\nmass = 1\n",
       "node[0].x", "[1, nan, 0]", "finite"},
      {"inf modulus", kSim + "[[material]]\nname = \"c\"\nE = inf\n", "material[0].E", "inf",
       "finite"},
      {"negative section size", kSim + kMat + "[[section]]\nname = \"s\"\nb = -0.3\nh = 0.3\n",
       "section[0].b", "-0.3", "> 0"},
      {"section with b and A", kSim + "[[section]]\nname = \"s\"\nb = 0.3\nh = 0.3\nA = 0.09\n",
       "section[0].A", "0.09", "not both"},
      {"section missing J", kSim + "[[section]]\nname = \"s\"\nA = 1\nIy = 1\nIz = 1\n",
       "section[0].J", "(missing)", "missing"},
      {"missing section reference",
       kSim + kMat + kSec + kNodes +
           "[[element]]\nnodes = [0, 1]\nmaterial = \"c\"\nsection = \"beam\"\n",
       "element[0].section", "\"beam\"", "unknown section"},
      {"missing material reference",
       kSim + kMat + kSec + kNodes +
           "[[element]]\nnodes = [0, 1]\nmaterial = \"steel\"\nsection = \"s\"\n",
       "element[0].material", "\"steel\"", "unknown material"},
      {"duplicate node id",
       kSim + kMat + kSec + kNodes + "[[node]]\nid = 1\nx = [2, 0, 0]\n" + Element("[0, 1]"),
       "node[2].id", "1", "duplicate node id (first at node[1])"},
      {"duplicate material name", kSim + kMat + kMat, "material[1].name", "\"c\"", "duplicate"},
      {"element on one node", kSim + kMat + kSec + kNodes + Element("[1, 1]"), "element[0].nodes",
       "[1, 1]", "same node"},
      {"zero length element",
       kSim + kMat + kSec + kNodes + "[[node]]\nid = 2\nx = [1, 0, 0]\n" + Element("[1, 2]") +
           Element("[0, 1]"),
       "element[0].nodes", "[1, 2]", "zero length"},
      {"unknown node in element", kSim + kMat + kSec + kNodes + Element("[0, 7]"),
       "element[0].nodes", "[0, 7]", "unknown node id 7"},
      {"unknown element kind", kSim + kMat + kSec + kNodes + Element("[0, 1]", "kind = \"wall\"\n"),
       "element[0].kind", "\"wall\"", "column"},
      {"loose node without mass", kGood + "[[node]]\nid = 5\nx = [3, 3, 3]\nradius = 0.1\n",
       "node[2].mass", "(missing)", "node 5 has no element"},
      {"negative mass", kSim + "[[node]]\nid = 0\nx = [0, 0, 0]\nradius = 1\nmass = -2\n",
       "node[0].mass", "-2", "> 0"},
      {"zero radius", kSim + "[[node]]\nid = 0\nx = [0, 0, 0]\nradius = 0\nmass = 2\n",
       "node[0].radius", "0", "> 0"},
      {"float node id", kSim + "[[node]]\nid = 1.5\nx = [0, 0, 0]\n", "node[0].id", "1.5",
       "integer"},
      {"two-component position", kSim + "[[node]]\nid = 1\nx = [0, 0]\n", "node[0].x", "[0, 0]",
       "3 numbers"},
      {"unknown support", kSim + "[[node]]\nid = 1\nx = [0, 0, 0]\nfixed = \"welded\"\n",
       "node[0].fixed", "\"welded\"", "clamped"},
      {"misspelt node key", kSim + "[[node]]\nid = 1\nx = [0, 0, 0]\nradious = 1\n",
       "node[0].radious", "1", "did you mean 'radius'"},
      {"node as a table", kSim + "[node]\nid = 1\n", "node", "{ id = 1 }", "[[node]]"},
      {"load on unknown node", kGood + "[[load]]\nnode = 9\nforce = [0, 0, 1]\n", "load[0].node",
       "9", "unknown node id 9"},
      {"no structure", kSim, "node", "(missing)", "no structure"},
      {"frame and nodes", kSim + "[frame]\n" + kNodes, "node", "[{ fixed = \"clamped\"",
       "must not also"},
      {"alpha zero", kSim + "[frame]\nalpha = 0\n", "frame.alpha", "0", "> 0"},
      {"alpha negative", kSim + "[frame]\nalpha = -0.6\n", "frame.alpha", "-0.6", "> 0"},
      {"cells below one", kSim + "[frame]\ncells = [0, 4, 4]\n", "frame.cells", "[0, 4, 4]",
       ">= 1"},
      {"cells not integers", kSim + "[frame]\ncells = [4.0, 4, 4]\n", "frame.cells", "[4.0, 4, 4]",
       "integers"},
      {"misspelt frame subtable", kSim + "[frame.concrte]\nE = 1\n", "frame.concrte", "{ E = 1 }",
       "did you mean 'concrete'"},
      {"concrete zero modulus", kSim + "[frame.concrete]\nE = 0\n", "frame.concrete.E", "0", "> 0"},
      {"negative n_beam", kSim + "[frame]\nn_beam = -1\n", "frame.n_beam", "-1", ">= 1"},
      {"nan frame size", kSim + "[frame]\nL = nan\n", "frame.L", "nan", "finite"},
      {"reinforcement ratio one", kSim + "[frame]\nrho_c = 1\n", "frame.rho_c", "1", "[0, 1)"},
      {"unknown failure rotation", kSim + "[frame]\n[plasticity]\nfailure_rotation = \"sum\"\n",
       "plasticity.failure_rotation", "\"sum\"", "expected \"max\" or \"resultant\""},
      {"failure rotation not a string", kSim + "[frame]\n[plasticity]\nfailure_rotation = 1\n",
       "plasticity.failure_rotation", "1", "expected a string"},
      {"unknown rotation threshold",
       kSim + "[frame]\n[plasticity]\nrotation_threshold = \"approx\"\n",
       "plasticity.rotation_threshold", "\"approx\"", "expected \"exact\" or \"table\""},
      {"unknown slab mass", kSim + "[frame]\nslab_mass = \"cells\"\n", "frame.slab_mass",
       "\"cells\"", "expected \"portions\" or \"elements\""},
      {"negative quiet duration", kSim + "[frame]\n[protocol]\nquiet_duration = -1\n",
       "protocol.quiet_duration", "-1", ">= 0"},
      {"unknown removal scenario", kSim + "[frame]\n[protocol]\nremove = [\"centre\"]\n",
       "protocol.remove[0]", "\"centre\"", "unknown removal scenario (expected \"corner\""},
      {"misspelt removal scenario",
       kSim + "[frame]\n[protocol]\nremove = [[1, 1, 1], \"long-side-midle\"]\n",
       "protocol.remove[1]", "\"long-side-midle\"", "did you mean 'long-side-middle'"},
      {"interior on one bay",
       kSim + "[frame]\ncells = [3, 1, 2]\n[protocol]\nremove = [\"interior\"]\n",
       "protocol.remove[0]", "\"interior\"", "no interior column on a frame of 3 x 1 bays"},
      {"interior on one bay in x",
       kSim + "[frame]\ncells = [1, 4, 2]\n[protocol]\nremove = [{ scenario = \"interior\" }]\n",
       "protocol.remove[0]", "{ scenario = \"interior\" }", "no interior column"},
      {"side middle on one bay",
       kSim + "[frame]\ncells = [3, 1, 2]\n[protocol]\nremove = [\"short-side-middle\"]\n",
       "protocol.remove[0]", "\"short-side-middle\"",
       "the short side (y, 1 bay) has no column other than its corners"},
      {"scenario storey above the frame",
       kSim + "[frame]\n[protocol]\nremove = [{ scenario = \"corner\", storey = 5 }]\n",
       "protocol.remove[0]", "{ scenario = \"corner\", storey = 5 }",
       "storey 5 outside the frame (1 <= storey <= 4)"},
      {"scenario storey zero",
       kSim + "[frame]\ncells = [4, 4, 2]\n[protocol]\nremove = [{ scenario = \"interior\", storey "
              "= 0 }]\n",
       "protocol.remove[0]", "{ scenario = \"interior\", storey = 0 }", "(1 <= storey <= 2)"},
      {"scenario storey not an integer",
       kSim + "[frame]\n[protocol]\nremove = [{ scenario = \"corner\", storey = 1.5 }]\n",
       "protocol.remove[0].storey", "1.5", "expected an integer"},
      {"scenario table without a name", kSim + "[frame]\n[protocol]\nremove = [{ storey = 2 }]\n",
       "protocol.remove[0].scenario", "(missing)", "missing required key"},
      {"misspelt scenario table key",
       kSim + "[frame]\n[protocol]\nremove = [{ scenario = \"corner\", storeys = 2 }]\n",
       "protocol.remove[0].storeys", "2", "did you mean 'storey'"},
      {"scenario not in an array", kSim + "[frame]\n[protocol]\nremove = \"corner\"\n",
       "protocol.remove", "\"corner\"", "expected an array, e.g. remove = [\"corner\"]"},
      {"removal item of another type", kSim + "[frame]\n[protocol]\nremove = [true]\n",
       "protocol.remove[0]", "true", "a scenario name"},
      {"scenario and triple on the same column",
       kSim + "[frame]\n[protocol]\nremove = [\"long-side-middle\", [2, 0, 1]]\n",
       "protocol.remove[1]", "[2, 0, 1]", "the same column as protocol.remove[0] ([2, 0, 1])"},
      {"scenario without a frame", kGood + "[protocol]\nremove = [\"corner\"]\n", "protocol.remove",
       "[\"corner\"]", "needs a [frame] scene"},
  };
}

TEST(ParseScene, BadInputGivesOneLineNamingFileKeyAndValue) {
  const std::vector<BadCase> cases = BadCases();
  ASSERT_GE(cases.size(), 15u);
  ASSERT_NO_THROW(ParseScene(kGood, "good.toml"));
  test::ExpectRefusedInOneLine(cases);
}

// ---- Named removal scenarios (GSA 2016, UFC 4-023-03): docs/scene-format.md ------------

Scene FrameWithRemoval(int nx, int ny, int nz, const std::string& remove) {
  return ParseScene(kSim + "[frame]\ncells = [" + std::to_string(nx) + ", " + std::to_string(ny) +
                        ", " + std::to_string(nz) + "]\n[protocol]\nremove = " + remove + "\n",
                    "scenarios.toml");
}

struct ScenarioCase {
  int nx, ny, nz;
  const char* name;
  int i, j;
};

TEST(ParseScene, RemovalScenariosResolveOnFramesOfSeveralSizes) {
  const std::vector<ScenarioCase> cases = {
      // Square, even: the long side is the x side (y = 0 facade), middles exact.
      {4, 4, 4, "corner", 0, 0},
      {4, 4, 4, "long-side-middle", 2, 0},
      {4, 4, 4, "short-side-middle", 0, 2},
      {4, 4, 4, "interior", 2, 2},
      // Longer in x, odd bays: the column just before the middle; the centre (2.5, 1.5) ties
      // four interior columns, the smaller indices win.
      {5, 3, 2, "corner", 0, 0},
      {5, 3, 2, "long-side-middle", 2, 0},
      {5, 3, 2, "short-side-middle", 0, 1},
      {5, 3, 2, "interior", 2, 1},
      // Longer in y: the long side is the x = 0 facade.
      {2, 6, 3, "corner", 0, 0},
      {2, 6, 3, "long-side-middle", 0, 3},
      {2, 6, 3, "short-side-middle", 1, 0},
      {2, 6, 3, "interior", 1, 3},
      // Square, odd.
      {3, 3, 1, "long-side-middle", 1, 0},
      {3, 3, 1, "short-side-middle", 0, 1},
      {3, 3, 1, "interior", 1, 1},
      // One bay in a direction still has a corner and middles of the other side.
      {1, 1, 1, "corner", 0, 0},
      {3, 1, 1, "long-side-middle", 1, 0},
      {1, 4, 2, "long-side-middle", 0, 2},
  };
  for (const ScenarioCase& c : cases) {
    SCOPED_TRACE(std::to_string(c.nx) + "x" + std::to_string(c.ny) + "x" + std::to_string(c.nz) +
                 " " + c.name);
    for (const std::string& form : {"[\"" + std::string(c.name) + "\"]",
                                    "[{ scenario = \"" + std::string(c.name) + "\" }]"}) {
      const Scene s = FrameWithRemoval(c.nx, c.ny, c.nz, form);
      ASSERT_EQ(s.protocol.remove.size(), 1u) << form;
      EXPECT_EQ(s.protocol.remove[0].i, c.i) << form;
      EXPECT_EQ(s.protocol.remove[0].j, c.j) << form;
      EXPECT_EQ(s.protocol.remove[0].storey, 1) << form;  // the ground storey by default
      EXPECT_FALSE(ColumnElements(s, c.i, c.j, 1).empty()) << form;
    }
    // Every storey of the frame, by the table form.
    for (int storey = 1; storey <= c.nz; ++storey) {
      const Scene s = FrameWithRemoval(c.nx, c.ny, c.nz,
                                       "[{ scenario = \"" + std::string(c.name) +
                                           "\", storey = " + std::to_string(storey) + " }]");
      ASSERT_EQ(s.protocol.remove.size(), 1u);
      EXPECT_EQ(s.protocol.remove[0].i, c.i);
      EXPECT_EQ(s.protocol.remove[0].j, c.j);
      EXPECT_EQ(s.protocol.remove[0].storey, storey);
    }
  }
}

TEST(ParseScene, RemovalScenariosMixWithTriplesInOrder) {
  const Scene s = FrameWithRemoval(
      5, 3, 2,
      "[\"corner\", [4, 3, 2], { scenario = \"interior\", storey = 2 }, \"short-side-middle\"]");
  ASSERT_EQ(s.protocol.remove.size(), 4u);
  const int expected[4][3] = {{0, 0, 1}, {4, 3, 2}, {2, 1, 2}, {0, 1, 1}};
  for (int k = 0; k < 4; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(s.protocol.remove[k].i, expected[k][0]);
    EXPECT_EQ(s.protocol.remove[k].j, expected[k][1]);
    EXPECT_EQ(s.protocol.remove[k].storey, expected[k][2]);
  }
  // The same scenario at two storeys is two columns.
  const Scene two =
      FrameWithRemoval(4, 4, 4, "[\"corner\", { scenario = \"corner\", storey = 2 }]");
  ASSERT_EQ(two.protocol.remove.size(), 2u);
  EXPECT_EQ(two.protocol.remove[1].storey, 2);
  // An empty list still removes nothing, and no key still means the paper's column.
  EXPECT_TRUE(FrameWithRemoval(4, 4, 4, "[]").protocol.remove.empty());
  const Scene paper = ParseScene(kSim + "[frame]\ncells = [5, 3, 2]\n[protocol]\n", "p.toml");
  ASSERT_EQ(paper.protocol.remove.size(), 1u);
  EXPECT_EQ(paper.protocol.remove[0].i, 2);
  EXPECT_EQ(paper.protocol.remove[0].j, 0);
}

TEST(ApplySceneOverrides, SetsANamedRemovalScenario) {
  const std::string base = kSim + "[frame]\ncells = [5, 3, 2]\n[protocol]\nremove = [[1, 0, 1]]\n";
  const Scene s = ParseScene(
      ApplySceneOverrides(base, "s.toml", {"protocol.remove=[\"long-side-middle\"]"}, "--set"),
      "s.toml");
  ASSERT_EQ(s.protocol.remove.size(), 1u);
  EXPECT_EQ(s.protocol.remove[0].i, 2);
  EXPECT_EQ(s.protocol.remove[0].j, 0);
  const Scene t = ParseScene(
      ApplySceneOverrides(base, "s.toml",
                          {"protocol.remove=[{scenario=\"interior\",storey=2}, [0,0,1]]"}, "--set"),
      "s.toml");
  ASSERT_EQ(t.protocol.remove.size(), 2u);
  EXPECT_EQ(t.protocol.remove[0].i, 2);
  EXPECT_EQ(t.protocol.remove[0].j, 1);
  EXPECT_EQ(t.protocol.remove[0].storey, 2);
  EXPECT_EQ(t.protocol.remove[1].i, 0);
  EXPECT_EQ(t.protocol.remove[1].storey, 1);
}

TEST(ParseScene, LongValuesAreCutToOneShortLine) {
  std::string nodes = kSim + "[frame]\n";
  for (int k = 0; k < 50; ++k) nodes += "[[node]]\nid = " + std::to_string(k) + "\nx = [0,0,0]\n";
  try {
    ParseScene(nodes, "long.toml");
    FAIL();
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("...': "), std::string::npos) << message;
    EXPECT_LT(message.size(), 250u);
  }
}

TEST(ParseScene, SyntaxErrorNamesFileLineAndColumn) {
  try {
    ParseScene("[simulation]\nt_end = 1\nx = = 2\n", "syntax.toml");
    FAIL();
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind("syntax.toml:3:", 0), 0u) << message;
    EXPECT_NE(message.find("TOML syntax error"), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  // Redefined keys are syntax errors in TOML.
  EXPECT_THROW(ParseScene("[simulation]\nt_end = 1\nt_end = 2\n", "dup.toml"), InputError);
}

// toml++ 3.3.0 reaches an unreachable branch (undefined behaviour) for a non-ASCII character
// where only ASCII is valid TOML, or first after a line-ending backslash in a multi-line string
// (found by the scene fuzzer, docs/RELIABILITY.md 7): such text is refused before toml++
// sees it, naming the line and column; non-ASCII text in strings and comments stays valid.
TEST(CheckTomlText, RefusesWhatTomlPlusPlusMisreadsAndKeepsUnicodeInStringsAndComments) {
  const std::vector<std::string> ok = {
      "# b\xC3\xA9ton, 20 \xC2\xB0"
      "C\nx = 1\n",
      "name = \"b\xC3\xA9ton\"\n",
      "name = 'b\xC3\xA9ton' # \xC3\xA9\n",
      "s = \"\"\"\nb\xC3\xA9ton\"\"\"\n",
      "s = '''\\\n\xC3\xA9'''\n",
      "s = \"\\\"\xC3\xA9\"\n",
      "\"b\xC3\xA9ton\" = 1\n",
      "\xEF\xBB\xBFx = 1\n",
      "s = \"\"\"\\\n  x\xC3\xA9\"\"\"\n",
      "s = \"\"\"a\"\"\"\"\"\n",
      "x = {a = \"\xC3\xA9\", b = [1, \"\xC3\xA9\"], c = 1979-05-27T07:32:00Z}\n",
      "a.\"\xC3\xA9\" = 1\n[b.\"\xC3\xA9\"]\nx = [\n  1, # \xC3\xA9\n  -2.5e3,\n]\ny = 'z'\n",
  };
  for (const std::string& text : ok) {
    EXPECT_NO_THROW(CheckTomlText(text, "ok.toml")) << text;
    // Valid TOML, read by toml++ (the overrides parse and rewrite the text).
    EXPECT_NO_THROW(ApplySceneOverrides(text, "ok.toml", {"zz=1"}, "--set")) << text;
  }
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"x = 1\nb\xC3\xA9ton = 1\n", "bad.toml:2:2:"},
      {"[b\xC3\xA9ton]\n", "bad.toml:1:3:"},
      {"[ \xD2\x93]\n", "bad.toml:1:3:"},
      {"x = \xC3\xA9\n", "bad.toml:1:5:"},
      {"x = \"a\" \xC3\xA9\n", "bad.toml:1:9:"},
      {"s = \"\"\"\\\n\xC2\xA7\"\"\"\n", "bad.toml:2:1:"},
      {"s = \"\"\"\\  \r\n\n   \xC2\xA7\"\"\"\n", "bad.toml:3:4:"},
      // toml++ reads a bare value on past a quote: these strings are inside the value.
      {"x = 1.\"\xC3\xA9\"\n", "bad.toml:1:7:"},
      {"x = [1[\"\xC3\xA9\"]]\n", "bad.toml:1:8:"},
      {"x = a=\"\xC3\xA9\"\n", "bad.toml:1:7:"},
      {"t = 0.01\x11\"t\xC3\xABst\" = 1\n", "bad.toml:1:10:"},
  };
  for (const auto& [text, where] : bad) {
    try {
      CheckTomlText(text, "bad.toml");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_EQ(message.rfind(where + " TOML syntax error: a ", 0), 0u) << message;
    }
  }
  // Through the scene reader and a --set value.
  EXPECT_THROW(ParseScene("[simulation]\nt_end = 1\n[\xC3\xA9]\n", "s.toml"), InputError);
  EXPECT_THROW(ApplySceneOverrides("x = 1\n", "s.toml", {"x=\xC3\xA9"}, "--set"), InputError);
}

// toml++ 3.3.0's formatter (which writes the scene back after --set) casts log10 of each array
// value to an integer, undefined for NaN and infinity (found by the sanitized tests): such a
// value is refused first, naming its key, as the scene reader would.
TEST(ApplySceneOverrides, RefusesNonFiniteNumbersBeforeWritingTheSceneBack) {
  for (const std::string value : {"nan", "inf", "-inf"}) {
    try {
      ApplySceneOverrides("[simulation]\ngravity = [0.0, 0.0, -9.81]\n", "s.toml",
                          {"simulation.gravity=[0.0, 0.0, " + value + "]"}, "--set");
      ADD_FAILURE() << value;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()),
                "s.toml: key 'simulation.gravity[2]': value '" + value + "': must be finite");
    }
  }
  EXPECT_THROW(ApplySceneOverrides("t = 1\n", "s.toml", {"x=nan"}, "--set"), InputError);
}

TEST(LoadScene, ReadsAFileAndReportsAMissingOne) {
  const std::string path = ::testing::TempDir() + "/rubble_scene_io_test.toml";
  {
    std::ofstream out(path);
    out << kGood;
  }
  const Scene s = LoadScene(path);
  EXPECT_EQ(s.source_path, path);
  EXPECT_EQ(s.source_text, kGood);
  EXPECT_EQ(s.nodes.size(), 2u);
  std::remove(path.c_str());
  try {
    LoadScene("/nonexistent/scene.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/nonexistent/scene.toml: ", 0), 0u) << e.what();
  }
}

TEST(Examples, FrameExampleParses) {
  const Scene s = LoadScene(RUBBLE_SOURCE_DIR "/examples/frame-4x4x4.toml");
  ASSERT_TRUE(s.frame.has_value());
  EXPECT_EQ(s.frame->alpha, 0.6);
  EXPECT_EQ(s.nodes.size(), 20669u);
  EXPECT_EQ(s.elements.size(), 39236u);
  EXPECT_EQ(s.simulation.integrator, IntegratorKind::kGear5);
  EXPECT_GT(s.simulation.global_damping, 0.0);
  EXPECT_LE(s.simulation.t_end, 0.05);
  EXPECT_FALSE(s.loads.empty());
}

TEST(Examples, CantileverExampleParses) {
  const Scene s = LoadScene(RUBBLE_SOURCE_DIR "/examples/cantilever.toml");
  EXPECT_FALSE(s.frame.has_value());
  ASSERT_EQ(s.elements.size(), 8u);
  ASSERT_EQ(s.nodes.size(), 9u);
  EXPECT_EQ(s.nodes.front().support, Support::kClamped);
  double length = 0;
  for (const ElementRecord& e : s.elements) length += (s.nodes[e.n1].x - s.nodes[e.n0].x).norm();
  EXPECT_NEAR(length, 4.0, kTol);
  ASSERT_EQ(s.loads.size(), 1u);
  EXPECT_EQ(s.loads[0].node, 8);
  EXPECT_GT(s.simulation.global_damping, 0.0);
}

// `rubble run --resume` accepts the scene file when only its comments, layout or key order
// changed since the run file was written, and refuses it for any value that changed.
TEST(SameSceneContent, IgnoresCommentsLayoutAndKeyOrderNotValues) {
  const std::string a =
      "[simulation]\nt_end = 1.0\ndt = 1e-5\n\n[frame]\ncells = [4, 4, 2]\nalpha = 0.6\n";
  EXPECT_TRUE(SameSceneContent(a, a));
  EXPECT_TRUE(SameSceneContent(a, "# a comment\n" + a + "# at the end\n"));
  EXPECT_TRUE(SameSceneContent(
      a,
      "[frame]\nalpha = 0.6   # moved\ncells = [4,4,2]\n[simulation]\ndt = 1e-5\nt_end = 1.0\n"));
  EXPECT_FALSE(SameSceneContent(a,
                                "[simulation]\nt_end = 1.0\ndt = 1e-5\n\n[frame]\n"
                                "cells = [4, 4, 2]\nalpha = 0.61\n"));
  EXPECT_FALSE(SameSceneContent(a, a + "beta = 0.2\n"));  // a key more
  EXPECT_FALSE(SameSceneContent("[simulation]\nt_end = 1\n",
                                "[simulation]\nt_end = 1.0\n"));  // integer against float
  EXPECT_FALSE(SameSceneContent(a, "[simulation\n"));             // not TOML
  EXPECT_TRUE(SameSceneContent("[simulation\n", "[simulation\n"));
  // The --set form (ApplySceneOverrides re-formats the table, comments dropped) of the same
  // values says the same as the file.
  EXPECT_TRUE(SameSceneContent(ApplySceneOverrides(a, "", {"frame.alpha=0.6"}, "--set"), a));
}

}  // namespace
}  // namespace rubble
