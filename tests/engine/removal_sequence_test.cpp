// Timed removal sequences ([[protocol.sequence]], docs/scene-format.md "Removal sequences"):
// the groups read back and resolved to elements, bad groups refused with one line, explicit
// scenes losing elements by index and by tag at their times, a frame losing two groups at two
// times, and a one-group sequence running as the `remove` list does. Resumption across a
// group: tests/engine/checkpoint_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "bad_scenes.hpp"
#include "common/test_files.hpp"
#include "rubble/engine/frame.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

const std::string kSim = "[simulation]\nt_end = 1.0\n";
// A 2 x 1 x 1 frame of 3 elements per column and 4 per beam span.
const std::string kFrame = "[frame]\ncells = [2, 1, 1]\nn_column = 3\nn_beam = 4\n";
// A clamped line of four 1 m elements along x; elements 1 and 2 tagged "mid".
const std::string kLine = R"(
[[material]]
name = "c"
[[section]]
name = "s"
b = 0.2
h = 0.2
[[node]]
id = 0
x = [0, 0, 1]
fixed = "clamped"
[[node]]
id = 1
x = [1, 0, 1]
[[node]]
id = 2
x = [2, 0, 1]
[[node]]
id = 3
x = [3, 0, 1]
[[node]]
id = 4
x = [4, 0, 1]
[[element]]
nodes = [0, 1]
material = "c"
section = "s"
[[element]]
nodes = [1, 2]
material = "c"
section = "s"
tag = "mid"
[[element]]
nodes = [2, 3]
material = "c"
section = "s"
tag = "mid"
[[element]]
nodes = [3, 4]
material = "c"
section = "s"
)";

TEST(RemovalSequence, GroupsReadBackAndResolveToElements) {
  const Scene s = ParseScene(kSim + kFrame + R"(
[protocol]
[[protocol.sequence]]
time = 0.0
columns = [[1, 0, 1], "corner"]
[[protocol.sequence]]
time = 0.25
beams = [{ axis = "x", i = 1, j = 1, storey = 1 }, { axis = "y", i = 2, j = 0, storey = 1 }]
slabs = [{ i = 0, j = 0, storey = 1 }]
)",
                             "seq.toml");
  const ProtocolOptions& p = s.protocol;
  EXPECT_TRUE(p.remove.empty());  // no default column beside a sequence
  ASSERT_EQ(p.sequence.size(), 2u);
  EXPECT_EQ(p.sequence[0].time, 0.0);
  ASSERT_EQ(p.sequence[0].columns.size(), 2u);
  EXPECT_EQ(p.sequence[0].columns[1].i, 0);
  EXPECT_EQ(p.sequence[0].columns[1].j, 0);
  EXPECT_EQ(p.sequence[1].time, 0.25);
  ASSERT_EQ(p.sequence[1].beams.size(), 2u);
  EXPECT_EQ(p.sequence[1].beams[1].axis, BeamRef::Axis::kY);
  EXPECT_EQ(p.sequence[1].beams[1].i, 2);
  ASSERT_EQ(p.sequence[1].slabs.size(), 1u);

  // A beam span: n_beam beam elements of its floor, along it in order, on its line.
  const std::vector<int> beam = BeamElements(s, p.sequence[1].beams[0]);
  ASSERT_EQ(beam.size(), 4u);
  double x = -1;
  for (int e : beam) {
    const ElementRecord& el = s.elements[e];
    EXPECT_EQ(el.kind, MemberKind::kBeam);
    EXPECT_EQ(el.storey, 1);
    const Vec3 a = s.nodes[el.n0].x, b = s.nodes[el.n1].x;
    EXPECT_NEAR(a.y(), 4.0, 1e-9);  // y = j L
    EXPECT_NEAR(b.y(), 4.0, 1e-9);
    EXPECT_GE(std::min(a.x(), b.x()), 4.0 - 1e-9);  // from i L to (i + 1) L
    EXPECT_LE(std::max(a.x(), b.x()), 8.0 + 1e-9);
    EXPECT_GT(std::min(a.x(), b.x()), x);
    x = std::min(a.x(), b.x());
  }
  // A panel: the slab grid inside one bay, 2 n_b (n_b - 1) elements.
  const std::vector<int> panel = PanelElements(s, p.sequence[1].slabs[0]);
  EXPECT_EQ(panel.size(), 2u * 4u * 3u);
  for (int e : panel) EXPECT_EQ(s.elements[e].kind, MemberKind::kSlab);

  const Simulation sim(s, 1);
  ASSERT_EQ(sim.NumRemovalGroups(), 2u);
  EXPECT_EQ(sim.RemovalGroupTime(1), 0.25);
  // Two columns of 3, then two spans of 4 and a panel of 24, in the group's order.
  std::vector<int> want = ColumnElements(s, 1, 0, 1);
  for (int e : ColumnElements(s, 0, 0, 1)) want.push_back(e);
  want.insert(want.end(), beam.begin(), beam.end());
  for (int e : BeamElements(s, p.sequence[1].beams[1])) want.push_back(e);
  want.insert(want.end(), panel.begin(), panel.end());
  EXPECT_EQ(sim.removal_elements(), want);
}

TEST(RemovalSequence, ExplicitGroupsByIndexAndTag) {
  const Scene s = ParseScene(kSim + kLine + R"(
[protocol]
[[protocol.sequence]]
time = 0.1
elements = [3]
[[protocol.sequence]]
time = 0.2
tags = ["mid"]
)",
                             "line.toml");
  EXPECT_EQ(s.elements[1].tag, "mid");
  EXPECT_EQ(s.elements[0].tag, "");
  ASSERT_EQ(s.protocol.sequence.size(), 2u);
  EXPECT_EQ(s.protocol.sequence[0].elements, std::vector<std::int64_t>{3});
  EXPECT_EQ(s.protocol.sequence[1].tags, std::vector<std::string>{"mid"});
  const Simulation sim(s, 1);
  EXPECT_EQ(sim.removal_elements(), (std::vector<int>{3, 1, 2}));
  // `--set` writes a sequence as an array of inline tables.
  const std::string base = kSim + kLine + "[protocol]\n";
  const Scene t = ParseScene(
      ApplySceneOverrides(base, "line.toml",
                          {"protocol.sequence=[{time=0, elements=[0]}, {time=1, tags=[\"mid\"]}]"},
                          "--set"),
      "line.toml");
  ASSERT_EQ(t.protocol.sequence.size(), 2u);
  EXPECT_EQ(t.protocol.sequence[1].time, 1.0);
}

using test::BadCase;

std::string Group(const std::string& body, const std::string& time = "0.0") {
  return "[[protocol.sequence]]\ntime = " + time + "\n" + body + "\n";
}

TEST(RemovalSequence, BadGroupsGiveOneLineNamingFileKeyAndValue) {
  const std::string frame = kSim + kFrame + "[protocol]\n";
  const std::string line = kSim + kLine + "[protocol]\n";
  const std::vector<BadCase> cases = {
      {"with remove", kSim + kFrame + "[protocol]\nremove = [[1, 0, 1]]\n" + Group("columns = []"),
       "protocol.remove", "[[1, 0, 1]]", "[[protocol.sequence]] replaces remove and removal_delay"},
      {"with removal_delay",
       kSim + kFrame + "[protocol]\nremoval_delay = 0.1\n" + Group("columns = [\"corner\"]"),
       "protocol.removal_delay", "0.1", "give one or the other"},
      {"not tables", frame + "sequence = 1\n", "protocol.sequence", "1", "expected one or more"},
      {"no group", frame + "sequence = []\n", "protocol.sequence", "[]", "expected one or more"},
      {"no time", frame + "[[protocol.sequence]]\ncolumns = [\"corner\"]\n",
       "protocol.sequence[0].time", "(missing)", "missing required key"},
      {"negative time", frame + Group("columns = [\"corner\"]", "-1"), "protocol.sequence[0].time",
       "-1", ">= 0"},
      {"time not a number", frame + Group("columns = [\"corner\"]", "\"soon\""),
       "protocol.sequence[0].time", "\"soon\"", "expected a number"},
      {"same time twice",
       frame + Group("columns = [\"corner\"]", "0.5") + Group("columns = [[1, 0, 1]]", "0.5"),
       "protocol.sequence[1].time", "0.5",
       "must be later than protocol.sequence[0].time = 0.5 (groups at one time are one group)"},
      {"earlier time", frame + Group("columns = [\"corner\"]", "0.5") + Group("slabs = []", "0.2"),
       "protocol.sequence[1].time", "0.2", "must be later than"},
      {"misspelt list", frame + Group("column = [\"corner\"]"), "protocol.sequence[0].column",
       "[\"corner\"]", "did you mean 'columns'"},
      {"nothing to remove", frame + Group("columns = []"), "protocol.sequence[0]",
       "{ columns = [], time = 0.0 }", "removes nothing"},
      {"list not an array", frame + Group("columns = \"corner\""), "protocol.sequence[0].columns",
       "\"corner\"", "expected an array, e.g. columns = [\"corner\"]"},
      {"columns without a frame", line + Group("columns = [\"corner\"]"),
       "protocol.sequence[0].columns", "[\"corner\"]", "columns need a [frame] scene"},
      {"beams without a frame", line + Group("beams = []"), "protocol.sequence[0].beams", "[]",
       "beams need a [frame] scene"},
      {"column outside", frame + Group("columns = [[3, 0, 1]]"), "protocol.sequence[0].columns[0]",
       "[3, 0, 1]", "outside the frame (0 <= i <= 2"},
      {"unknown scenario", frame + Group("columns = [\"centre\"]"),
       "protocol.sequence[0].columns[0]", "\"centre\"", "unknown removal scenario"},
      {"column twice", frame + Group("columns = [\"corner\", [0, 0, 1]]"),
       "protocol.sequence[0].columns[1]", "[0, 0, 1]",
       "is also removed by protocol.sequence[0].columns[0]"},
      {"column in two groups",
       frame + Group("columns = [[1, 1, 1]]") + Group("columns = [[1, 1, 1]]", "1"),
       "protocol.sequence[1].columns[0]", "[1, 1, 1]",
       "is also removed by protocol.sequence[0].columns[0]"},
      {"beam axis", frame + Group("beams = [{ axis = \"z\", i = 0, j = 0, storey = 1 }]"),
       "protocol.sequence[0].beams[0].axis", "\"z\"", "expected \"x\" or \"y\""},
      {"beam outside", frame + Group("beams = [{ axis = \"x\", i = 2, j = 0, storey = 1 }]"),
       "protocol.sequence[0].beams[0]", "{ axis = \"x\", i = 2, j = 0, storey = 1 }",
       "outside the frame (0 <= i <= 1, 0 <= j <= 1, 1 <= storey <= 1)"},
      {"beam along y outside",
       frame + Group("beams = [{ axis = \"y\", i = 0, j = 1, storey = 1 }]"),
       "protocol.sequence[0].beams[0]", "{ axis = \"y\", i = 0, j = 1, storey = 1 }",
       "outside the frame (0 <= i <= 2, 0 <= j <= 0"},
      {"beam storey missing", frame + Group("beams = [{ axis = \"x\", i = 0, j = 0 }]"),
       "protocol.sequence[0].beams[0].storey", "(missing)", "missing required key"},
      {"beam as a triple", frame + Group("beams = [[0, 0, 1]]"), "protocol.sequence[0].beams[0]",
       "[0, 0, 1]", "expected { axis = \"x\" or \"y\", i = I, j = J, storey = S }"},
      {"misspelt beam key", frame + Group("beams = [{ axes = \"x\", i = 0, j = 0, storey = 1 }]"),
       "protocol.sequence[0].beams[0].axes", "\"x\"", "did you mean 'axis'"},
      {"slab outside", frame + Group("slabs = [{ i = 0, j = 1, storey = 1 }]"),
       "protocol.sequence[0].slabs[0]", "{ i = 0, j = 1, storey = 1 }",
       "outside the frame (0 <= i <= 1, 0 <= j <= 0"},
      {"slab storey zero", frame + Group("slabs = [{ i = 0, j = 0, storey = 0 }]"),
       "protocol.sequence[0].slabs[0]", "{ i = 0, j = 0, storey = 0 }", "1 <= storey <= 1"},
      {"element index out of range", line + Group("elements = [4]"),
       "protocol.sequence[0].elements[0]", "4",
       "no such element (the scene has 4, indices 0 to 4 - 1 in the order of [[element]])"},
      {"negative element index", line + Group("elements = [-1]"),
       "protocol.sequence[0].elements[0]", "-1", "no such element"},
      {"element index not an integer", line + Group("elements = [1.0]"),
       "protocol.sequence[0].elements[0]", "1.0", "expected an integer"},
      {"element listed twice", line + Group("elements = [2, 2]"),
       "protocol.sequence[0].elements[1]", "2",
       "element 2 is also removed by protocol.sequence[0].elements[0]"},
      {"tag and index of one element",
       line + Group("elements = [1]") + Group("tags = [\"mid\"]", "1"),
       "protocol.sequence[1].tags[0]", "\"mid\"",
       "element 1 is also removed by protocol.sequence[0].elements[0]"},
      {"unknown tag", line + Group("tags = [\"top\"]"), "protocol.sequence[0].tags[0]", "\"top\"",
       "no [[element]] has this tag"},
      {"tag on a frame", frame + Group("tags = [\"mid\"]"), "protocol.sequence[0].tags[0]",
       "\"mid\"", "(a [frame] scene has no tags)"},
      {"tag not a string", line + Group("tags = [1]"), "protocol.sequence[0].tags[0]", "1",
       "expected a tag name"},
      {"empty element tag",
       kSim + "[[material]]\nname = \"c\"\n[[section]]\nname = \"s\"\nb = 0.2\nh = 0.2\n"
              "[[node]]\nid = 0\nx = [0, 0, 0]\n[[node]]\nid = 1\nx = [1, 0, 0]\n"
              "[[element]]\nnodes = [0, 1]\nmaterial = \"c\"\nsection = \"s\"\ntag = \"\"\n",
       "element[0].tag", "\"\"", "must not be empty"},
  };
  ASSERT_NO_THROW(ParseScene(frame + Group("columns = [\"corner\"]"), "good.toml"));
  ASSERT_NO_THROW(ParseScene(line + Group("tags = [\"mid\"]"), "good.toml"));
  test::ExpectRefusedInOneLine(cases);
}

RunControl ControlOf(const Scene& s) {
  RunControl control;
  control.t_end = s.simulation.t_end;
  control.output_interval = s.simulation.output_interval;
  return control;
}

// The line under gravity without equilibration: the tip element goes at 0.1 s by its index,
// the two tagged ones at 0.2 s. Each is intact until its group's check and removed from then
// on, with cause "removed", and none counts as failed.
TEST(RemovalSequence, ExplicitSceneLosesElementsByIndexAndTagAtTheirTimes) {
  const std::string text = "[simulation]\nt_end = 0.3\noutput_interval = 0.01\n" + kLine + R"(
[protocol]
equilibrate = false
stop_at_rest = false
[[protocol.sequence]]
time = 0.1
elements = [3]
[[protocol.sequence]]
time = 0.2
tags = ["mid"]
)";
  const test::ScopedDir dir;
  for (const double t_end : {0.15, 0.3}) {
    SCOPED_TRACE(t_end);
    Scene s = ParseScene(text, "line.toml");
    s.simulation.t_end = t_end;
    Simulation sim(s, 1);
    const double dt = sim.dt();
    RunStatic run;
    sim.FillRunStatic(run);
    const std::string path = dir.File("line" + std::to_string(t_end) + ".h5");
    RunResult r;
    {
      RunWriter writer(path, run);
      r = RunSimulation(sim, &writer, ControlOf(s));
      writer.Close(r.status);
    }
    ASSERT_EQ(r.exit_code, 0) << r.status;
    EXPECT_EQ(r.end_phase, EndPhase::kTEnd);
    EXPECT_EQ(r.service_status, ServiceStatus::kNotChecked);
    EXPECT_EQ(r.failed_elements, 0u);  // removed, not failed
    ASSERT_EQ(r.removal_times.size(), 2u);
    // At the first check at or after its time (a check every frame here).
    EXPECT_GE(r.removal_times[0], 0.1 - dt);
    EXPECT_LE(r.removal_times[0], 0.1 + 0.01 + dt);
    EXPECT_EQ(r.removal_time, r.removal_times[0]);
    const Model& m = sim.model();
    EXPECT_FALSE(m.IsIntact(3));
    EXPECT_EQ(m.failure_cause()[3], static_cast<std::int8_t>(FailureCause::kRemoved));
    EXPECT_EQ(m.failure_time()[3], r.removal_times[0]);
    EXPECT_TRUE(m.IsIntact(0));
    const RunReader reader(path);
    EXPECT_EQ(reader.NumberAttribute("removal_time_0").value_or(-1), r.removal_times[0]);
    if (t_end < 0.2) {  // before the second group: still there
      EXPECT_TRUE(std::isnan(r.removal_times[1]));
      EXPECT_TRUE(m.IsIntact(1));
      EXPECT_TRUE(m.IsIntact(2));
      EXPECT_TRUE(std::isnan(reader.NumberAttribute("removal_time_1").value_or(0)));
      continue;
    }
    EXPECT_GE(r.removal_times[1], 0.2 - dt);
    EXPECT_LE(r.removal_times[1], 0.2 + 0.01 + dt);
    EXPECT_EQ(reader.NumberAttribute("removal_time_1").value_or(-1), r.removal_times[1]);
    for (int e : {1, 2}) {
      EXPECT_FALSE(m.IsIntact(e));
      EXPECT_EQ(m.failure_cause()[e], static_cast<std::int8_t>(FailureCause::kRemoved));
      EXPECT_EQ(m.failure_time()[e], r.removal_times[1]);
    }
  }
}

// The paper's frame in small, equilibrated statically: a column at the equilibrium, its
// neighbour across the bay 0.3 s later. With a rest threshold nothing stays above, the frame
// is "at rest" 0.1 s after a removal: after the first group the run still waits for the
// second (the collapse ends only after the last group).
std::string TwoGroupFrame(double second) {
  return "[simulation]\nt_end = 1.5\noutput_interval = 0.05\n"
         "[frame]\ncells = [2, 1, 1]\nn_column = 3\nn_beam = 4\nbeta = 0.2\n[plasticity]\n"
         "[protocol]\nequilibrium = \"static\"\nrest_kinetic_energy = 1e9\n"
         "[[protocol.sequence]]\ntime = 0.0\ncolumns = [[1, 0, 1]]\n"
         "[[protocol.sequence]]\ntime = " +
         std::to_string(second) + "\ncolumns = [[1, 1, 1]]\n";
}

TEST(RemovalSequence, FrameLosesTwoGroupsAtTheirTimes) {
  const Scene s = ParseScene(TwoGroupFrame(0.3), "frame.toml");
  Simulation sim(s, 1);
  const RunResult r = RunSimulation(sim, nullptr, ControlOf(s));
  ASSERT_EQ(r.exit_code, 0) << r.status;
  EXPECT_EQ(r.service_status, ServiceStatus::kIntact);
  EXPECT_EQ(r.equilibrium_time, 0.0);  // solved at the start
  ASSERT_EQ(r.removal_times.size(), 2u);
  EXPECT_EQ(r.removal_times[0], 0.0);  // at the equilibrium
  EXPECT_EQ(r.removal_time, 0.0);
  EXPECT_GE(r.removal_times[1], 0.3 - sim.dt());
  EXPECT_LE(r.removal_times[1], 0.3 + 0.05 + sim.dt());
  EXPECT_EQ(r.end_phase, EndPhase::kRest);
  EXPECT_GT(r.time, r.removal_times[1] + s.protocol.rest_duration);
  const Model& m = sim.model();
  for (int k : {0, 1}) {
    for (int e : ColumnElements(s, 1, k, 1)) {
      EXPECT_FALSE(m.IsIntact(e));
      EXPECT_EQ(m.failure_cause()[e], static_cast<std::int8_t>(FailureCause::kRemoved));
      EXPECT_EQ(m.failure_time()[e], r.removal_times[k]);
    }
  }
  for (int e : ColumnElements(s, 0, 0, 1)) EXPECT_TRUE(m.IsIntact(e));
  // Without the second group the run ends at rest before its time.
  Scene one = s;
  one.protocol.sequence.pop_back();
  Simulation sim1(one, 1);
  const RunResult r1 = RunSimulation(sim1, nullptr, ControlOf(one));
  ASSERT_EQ(r1.exit_code, 0) << r1.status;
  EXPECT_EQ(r1.end_phase, EndPhase::kRest);
  EXPECT_LT(r1.time, r.removal_times[1]);
}

// A sequence of one group is the `remove` list at `removal_delay`: the same run, bit for bit.
TEST(RemovalSequence, OneGroupIsTheRemoveList) {
  const std::string base =
      "[simulation]\nt_end = 0.6\noutput_interval = 0.05\n"
      "[frame]\ncells = [2, 1, 1]\nn_column = 3\nn_beam = 4\nbeta = 0.2\n"
      "[plasticity]\n[protocol]\nequilibrium = \"static\"\n";
  const Scene list =
      ParseScene(base + "remove = [[1, 0, 1], [2, 1, 1]]\nremoval_delay = 0.1\n", "list.toml");
  const Scene seq = ParseScene(base + Group("columns = [[1, 0, 1], [2, 1, 1]]", "0.1"), "seq.toml");
  Simulation a(list, 1), b(seq, 1);
  EXPECT_EQ(a.removal_elements(), b.removal_elements());
  const RunResult ra = RunSimulation(a, nullptr, ControlOf(list));
  const RunResult rb = RunSimulation(b, nullptr, ControlOf(seq));
  ASSERT_EQ(ra.exit_code, 0) << ra.status;
  EXPECT_EQ(ra.removal_time, rb.removal_time);
  EXPECT_EQ(ra.removal_times, rb.removal_times);
  EXPECT_EQ(ra.end_phase, rb.end_phase);
  EXPECT_EQ(ra.steps, rb.steps);
  EXPECT_EQ(ra.peak_kinetic_energy, rb.peak_kinetic_energy);
  Checkpoint ca, cb;
  a.SaveState(ca);
  b.SaveState(cb);
  ASSERT_EQ(ca.arrays.size(), cb.arrays.size());
  for (const StateArray& x : ca.arrays) {
    const StateArray* y = cb.Find(x.name);
    ASSERT_NE(y, nullptr) << x.name;
    EXPECT_TRUE(x.bytes == y->bytes) << x.name;
  }
}

}  // namespace
}  // namespace rubble
