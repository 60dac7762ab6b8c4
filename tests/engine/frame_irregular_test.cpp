// Irregular frames (docs/frame.md, "Irregular frames"): per-bay widths, per-storey heights and
// setbacks. The uniform keys and the explicit lists of the same geometry give the same scene bit
// for bit; counts, positions and masses against hand-computed values; setbacks' columns and
// panels; one-line errors; named removal scenarios; a short gravity run; the run file's lists.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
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

constexpr double kSumRelTol = 1e-11;  // sums of many lumped masses against a closed form
constexpr double kLengthTol = 1e-12;  // coordinates from exact grid arithmetic

Scene Generate(const FrameParams& p) {
  Scene scene;
  scene.source_path = "<test>";
  GenerateFrame(p, scene);
  return scene;
}

double TotalMass(const Scene& s) {
  double m = 0;
  for (const NodeRecord& n : s.nodes) m += *n.mass;
  return m;
}

// Every field GenerateFrame sets, compared exactly.
void ExpectSameScene(const Scene& a, const Scene& b) {
  ASSERT_EQ(a.sections.size(), b.sections.size());
  for (std::size_t k = 0; k < a.sections.size(); ++k) {
    const Section &x = a.sections[k], &y = b.sections[k];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.A, y.A);
    EXPECT_EQ(x.Iy, y.Iy);
    EXPECT_EQ(x.Iz, y.Iz);
    EXPECT_EQ(x.J, y.J);
    EXPECT_EQ(x.b, y.b);
    EXPECT_EQ(x.h, y.h);
    EXPECT_EQ(x.rho_s, y.rho_s);
    EXPECT_EQ(x.t_s, y.t_s);
  }
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  std::size_t differing = 0;
  for (std::size_t n = 0; n < a.nodes.size(); ++n) {
    const NodeRecord &x = a.nodes[n], &y = b.nodes[n];
    const bool same = x.id == y.id && x.x == y.x && *x.mass == *y.mass && *x.radius == *y.radius &&
                      x.support == y.support && x.kind == y.kind && x.storey == y.storey &&
                      x.panel == y.panel;
    differing += same ? 0 : 1;
  }
  EXPECT_EQ(differing, 0u);
  ASSERT_EQ(a.elements.size(), b.elements.size());
  differing = 0;
  for (std::size_t e = 0; e < a.elements.size(); ++e) {
    const ElementRecord &x = a.elements[e], &y = b.elements[e];
    const bool same = x.n0 == y.n0 && x.n1 == y.n1 && x.section == y.section &&
                      x.material == y.material && x.kind == y.kind && x.storey == y.storey;
    differing += same ? 0 : 1;
  }
  EXPECT_EQ(differing, 0u);
  ASSERT_EQ(a.loads.size(), b.loads.size());
  differing = 0;
  for (std::size_t l = 0; l < a.loads.size(); ++l) {
    differing += a.loads[l].node == b.loads[l].node && a.loads[l].force == b.loads[l].force ? 0 : 1;
  }
  EXPECT_EQ(differing, 0u);
}

TEST(IrregularFrame, UniformKeysEqualTheExplicitListsBitForBit) {
  for (double alpha : {0.6, 1.0, 1.43}) {
    SCOPED_TRACE(alpha);
    FrameParams uniform;
    uniform.alpha = alpha;
    FrameParams lists = uniform;
    lists.bays_x.assign(4, 4.0);
    lists.bays_y.assign(4, 4.0);
    lists.storey_heights.assign(4, 3.0);
    ExpectSameScene(Generate(uniform), Generate(lists));
  }
  // Through the scene reader, with the counts from the lists (no cells, L, H).
  const std::string sim = "[simulation]\nt_end = 1\n";
  const Scene a = ParseScene(sim + "[frame]\ncells = [3, 2, 2]\nL = 5\nH = 3.5\n", "a.toml");
  const Scene b = ParseScene(
      sim + "[frame]\nbays_x = [5, 5, 5]\nbays_y = [5.0, 5.0]\nstoreys = [3.5, 3.5]\n", "b.toml");
  ExpectSameScene(a, b);
  EXPECT_EQ(b.frame->cells_x, 3);
  EXPECT_EQ(b.frame->cells_y, 2);
  EXPECT_EQ(b.frame->storeys, 2);
  EXPECT_FALSE(IsRegularFrame(*b.frame));
  EXPECT_TRUE(IsRegularFrame(*a.frame));
}

// bays_x = [4, 6], bays_y = [5], storeys = [4.5, 3] at alpha = 1: every member has n = 10
// (h = 0.1 x its length), so the grid is 21 x 11 per floor and 2 x 3 column lines.
FrameParams TwoBays() {
  FrameParams p;
  p.cells_x = 2;
  p.cells_y = 1;
  p.storeys = 2;
  p.bays_x = {4.0, 6.0};
  p.bays_y = {5.0};
  p.storey_heights = {4.5, 3.0};
  return p;
}

TEST(IrregularFrame, CountsPositionsAndSectionsFollowEachMember) {
  const FrameParams p = TwoBays();
  const FrameGeometry g = ComputeFrameGeometry(p);
  EXPECT_EQ(g.x, (std::vector<double>{0.0, 4.0, 10.0}));
  EXPECT_EQ(g.y, (std::vector<double>{0.0, 5.0}));
  EXPECT_EQ(g.z, (std::vector<double>{0.0, 4.5, 7.5}));
  EXPECT_EQ(g.n_beam_x, (std::vector<int>{10, 10}));
  EXPECT_EQ(g.n_column_storey, (std::vector<int>{10, 10}));
  const Scene s = Generate(p);
  // 6 base nodes, 6 x 9 column interior nodes per storey, 21 x 11 per floor.
  EXPECT_EQ(s.nodes.size(), 6u + 2u * 54u + 2u * 231u);
  // 60 column elements per storey; per floor 11 rows of 20 along x, 21 columns of 10 along y.
  EXPECT_EQ(s.elements.size(), 2u * 60u + 2u * (11u * 20u + 21u * 10u));
  EXPECT_EQ(static_cast<std::int64_t>(s.nodes.size()), g.node_count);
  EXPECT_EQ(static_cast<std::int64_t>(s.elements.size()), g.element_count);
  // The joint (2, 1) of floor 1 and the column nodes of storey 2: spacing 3 / 10 from z = 4.5.
  const std::vector<int> column = ColumnNodes(s, 2, 1, 2);
  ASSERT_EQ(column.size(), 11u);
  EXPECT_EQ(s.nodes[column[0]].x, Vec3(10.0, 5.0, 4.5));
  EXPECT_NEAR(s.nodes[column[1]].x.z(), 4.8, kLengthTol);
  EXPECT_EQ(s.nodes[column[10]].x, Vec3(10.0, 5.0, 7.5));
  // Sections: a column per storey height, a beam per width (4, 6 along x; 5 along y), a slab
  // per panel and direction (thickness from the longer side: 0.1 and 0.12).
  ASSERT_EQ(s.sections.size(), 2u + 3u + 4u);
  EXPECT_NEAR(s.sections[0].h, 0.45, kLengthTol);
  EXPECT_NEAR(s.sections[1].h, 0.30, kLengthTol);
  EXPECT_NEAR(s.sections[2].h, 0.40, kLengthTol);
  EXPECT_NEAR(s.sections[2].b, 0.40 * 2.0 / 3.0, kLengthTol);
  EXPECT_NEAR(s.sections[3].h, 0.60, kLengthTol);
  EXPECT_NEAR(s.sections[4].h, 0.50, kLengthTol);
  for (const ElementRecord& e : s.elements) {
    const Vec3 a = s.nodes[e.n0].x, b = s.nodes[e.n1].x;
    const Section& sec = s.sections[e.section];
    EXPECT_EQ(sec.name, ToString(e.kind));
    // h^e / L^e = 1 for columns and beams (the paper's mesh rule, member by member).
    if (e.kind != MemberKind::kSlab) {
      EXPECT_NEAR(sec.h / (b - a).norm(), 1.0, 1e-9);
    } else {
      const bool wide = std::max(a.x(), b.x()) > 4.0 + kLengthTol;
      EXPECT_NEAR(sec.h, wide ? 0.12 : 0.10, kLengthTol);
      // Width: the grid spacing across (0.5 along x; 0.4 or 0.6 along y).
      const double across = std::abs(b.x() - a.x()) > 0 ? 0.5 : (wide ? 0.6 : 0.4);
      EXPECT_NEAR(sec.b, across, kLengthTol);
    }
  }
}

TEST(IrregularFrame, TotalMassIsTheGeneralisedFormula) {
  const FrameParams p = TwoBays();
  const Scene s = Generate(p);
  const double rho = p.concrete.density, d_b = p.delta_b;
  // Columns: 6 per storey, H b_c h_c with h_c = b_c = 0.1 H.
  const double columns = 6 * (4.5 * 0.45 * 0.45 + 3.0 * 0.3 * 0.3);
  // Beams per floor: two x lines of a 4 m and a 6 m span, three y lines of a 5 m span.
  const auto beam = [&](double w) { return w * (0.1 * w) * (d_b * 0.1 * w); };
  const double beams = 2 * (2 * (beam(4) + beam(6)) + 3 * beam(5));
  // Slabs per floor: 4 x 5 x 0.10 and 6 x 5 x 0.12; floor area 50 m^2.
  const double slabs = 2 * (20 * 0.10 + 30 * 0.12);
  const double expected = rho * (columns + beams + slabs) + p.dead_load * 2 * 50.0;
  EXPECT_NEAR(TotalMass(s), expected, kSumRelTol * expected);
  double live = 0;
  for (const LoadRecord& l : s.loads) live += l.force.z();
  EXPECT_NEAR(live, -p.live_load * 100.0, kSumRelTol * p.live_load * 100.0);
  // Panel ids and areas: each panel's interior slab nodes, 9 x 9 of them.
  const FrameGeometry g = ComputeFrameGeometry(p);
  std::map<int, int> nodes_of_panel;
  for (const NodeRecord& n : s.nodes) {
    if (n.panel >= 0) ++nodes_of_panel[n.panel];
  }
  EXPECT_EQ(nodes_of_panel, (std::map<int, int>{{0, 81}, {1, 81}, {2, 81}, {3, 81}}));
  EXPECT_EQ(PanelArea(g, 1), 30.0);
  EXPECT_EQ(PanelArea(g, 2), 20.0);
  EXPECT_TRUE(std::isnan(PanelArea(g, 4)));
}

// 3 x 2 bays, 3 storeys; storey 3 keeps only the bays between column lines 1..3 along x.
FrameParams Setback() {
  FrameParams p;
  p.cells_x = 3;
  p.cells_y = 2;
  p.storeys = 3;
  p.n_column = 2;
  p.n_beam = 2;
  p.setbacks = {FrameSetback{3, FrameBlock{1, 3, 0, 2}}};
  return p;
}

TEST(IrregularFrame, SetbackStoreysHaveOnlyTheirColumnsAndPanels) {
  const FrameParams p = Setback();
  const Scene s = Generate(p);
  const FrameGeometry g = ComputeFrameGeometry(p);
  // Storeys 1, 2: 12 column lines, floors 7 x 5; storey 3: 9 column lines, floor 5 x 5.
  EXPECT_EQ(s.nodes.size(), 12u + 2u * (12u + 35u) + (9u + 25u));
  EXPECT_EQ(s.elements.size(), 2u * (24u + 5u * 6u + 7u * 4u) + (18u + 5u * 4u + 5u * 4u));
  EXPECT_EQ(static_cast<std::int64_t>(s.nodes.size()), g.node_count);
  EXPECT_EQ(static_cast<std::int64_t>(s.elements.size()), g.element_count);
  std::set<std::pair<int, int>> lines;
  for (const ElementRecord& e : s.elements) {
    if (e.kind != MemberKind::kColumn || e.storey != 3) continue;
    const Vec3& x = s.nodes[e.n0].x;
    lines.emplace(static_cast<int>(std::lround(x.x() / 4)),
                  static_cast<int>(std::lround(x.y() / 4)));
  }
  EXPECT_EQ(lines.size(), 9u);
  EXPECT_EQ(lines.count({0, 0}), 0u);
  EXPECT_TRUE(ColumnElements(s, 0, 1, 3).empty());
  EXPECT_EQ(ColumnElements(s, 1, 1, 3).size(), 2u);
  // A storey-3 column stands on the floor-2 joint.
  EXPECT_EQ(s.elements[ColumnElements(s, 1, 1, 3)[0]].n0, ColumnNodes(s, 1, 1, 2).back());
  // Floor 3's nodes lie in x in [4, 12]; its panels are (1..2, 0..1); dead and live load only
  // on the 8 + 8 + 4 panels there are.
  std::set<int> panels;
  for (const NodeRecord& n : s.nodes) {
    if (n.storey == 3) {
      EXPECT_GE(n.x.x(), 4.0);
    }
    if (n.panel >= 0) panels.insert(n.panel);
  }
  EXPECT_EQ(panels.size(), 6u + 6u + 4u);
  EXPECT_EQ(panels.count(2 * 6 + 0), 0u);  // floor 3, panel (0, 0)
  EXPECT_EQ(panels.count(2 * 6 + 1), 1u);
  double live = 0;
  for (const LoadRecord& l : s.loads) live += l.force.z();
  const double area = 16.0 * (6 + 6 + 4);
  EXPECT_NEAR(live, -p.live_load * area, kSumRelTol * p.live_load * area);
}

using test::BadCase;

TEST(IrregularFrame, BadInputGivesOneLineNamingFileKeyAndValue) {
  const std::string f = "[simulation]\nt_end = 1\n[frame]\n";
  const std::string sb = f + "cells = [3, 2, 3]\n";
  const std::vector<BadCase> cases = {
      {"cells against bays_x", f + "cells = [4, 4, 4]\nbays_x = [4, 6, 4]\n", "frame.cells",
       "[4, 4, 4]", "conflicts with frame.bays_x (3 bays)"},
      {"cells against storeys", f + "cells = [3, 4, 4]\nbays_x = [4, 6, 4]\nstoreys = [4, 3]\n",
       "frame.cells", "[3, 4, 4]", "conflicts with frame.storeys (2 storeys)"},
      {"L with both lists", f + "L = 4\nbays_x = [4, 6]\nbays_y = [4]\n", "frame.L", "4",
       "conflicts with bays_x and bays_y"},
      {"H with storeys", f + "H = 3\nstoreys = [4.5, 3]\n", "frame.H", "3",
       "conflicts with storeys"},
      {"negative width", f + "bays_x = [4, -6]\n", "frame.bays_x[1]", "-6", "must be > 0"},
      {"zero height", f + "storeys = [0, 3]\n", "frame.storeys[0]", "0", "must be > 0"},
      {"not a number", f + "bays_y = [4, \"wide\"]\n", "frame.bays_y[1]", "\"wide\"",
       "expected a number"},
      {"empty list", f + "bays_x = []\n", "frame.bays_x", "[]", "expected a non-empty array"},
      {"setback at the ground", sb + "[[frame.setback]]\nfrom_storey = 1\nlines_x = [1, 3]\n",
       "frame.setback[0].from_storey", "1", "must be in 2..3"},
      {"setback above the top", sb + "[[frame.setback]]\nfrom_storey = 4\nlines_x = [1, 3]\n",
       "frame.setback[0].from_storey", "4", "must be in 2..3"},
      {"empty setback", sb + "[[frame.setback]]\nfrom_storey = 2\nlines_x = [2, 2]\n",
       "frame.setback[0].lines_x", "[2, 2]", "an empty block"},
      {"setback outside", sb + "[[frame.setback]]\nfrom_storey = 2\nlines_y = [0, 3]\n",
       "frame.setback[0].lines_y", "[0, 3]", "not within the storey below (column lines 0..2)"},
      {"setback not nested",
       sb + "[[frame.setback]]\nfrom_storey = 2\nlines_x = [1, 3]\n"
            "[[frame.setback]]\nfrom_storey = 3\nlines_x = [0, 2]\n",
       "frame.setback[1].lines_x", "[0, 2]", "not within the storey below (column lines 1..3)"},
      {"setbacks out of order",
       sb + "[[frame.setback]]\nfrom_storey = 3\nlines_x = [1, 3]\n"
            "[[frame.setback]]\nfrom_storey = 2\nlines_x = [1, 2]\n",
       "frame.setback[1].from_storey", "2", "above the previous setback's storey"},
      {"huge plan with a setback",
       f + "cells = [100000, 100000, 3]\n[[frame.setback]]\nfrom_storey = 2\nlines_x = [0, 1]\n",
       "frame", "alpha = 1, cells = [100000, 100000, 3]", "more than the limit 50000000"},
      {"setback key", sb + "[[frame.setback]]\nfrom_storey = 2\nbays_x = [1, 3]\n",
       "frame.setback[0].bays_x", "[1, 3]", "unknown key"},
      {"setback without storey", sb + "[[frame.setback]]\nlines_x = [1, 3]\n",
       "frame.setback[0].from_storey", "(missing)", "missing required key"},
      {"removed column set back",
       sb + "[[frame.setback]]\nfrom_storey = 3\nlines_x = [1, 3]\n"
            "[protocol]\nremove = [[0, 0, 3]]\n",
       "protocol.remove[0]", "[0, 0, 3]", "no column there: storey 3 is set back"},
      {"removed slab set back",
       sb + "[[frame.setback]]\nfrom_storey = 3\nlines_x = [1, 3]\n"
            "[[protocol.sequence]]\ntime = 0\n"
            "slabs = [{ i = 0, j = 0, storey = 3 }]\n",
       "protocol.sequence[0].slabs[0]", "{ i = 0, j = 0, storey = 3 }", "no slab panel there"},
  };
  test::ExpectRefusedInOneLine(cases);
}

TEST(IrregularFrame, NamedScenariosResolveOnTheStoreysBlock) {
  const std::string text =
      "[frame]\nbays_x = [4, 6, 4]\nbays_y = [4, 4]\nstoreys = [4.5, 3, 3]\nn_column = 2\n"
      "n_beam = 2\n[[frame.setback]]\nfrom_storey = 3\nlines_x = [1, 3]\n"
      "[simulation]\nt_end = 1\n[protocol]\n"
      "remove = [\"corner\", { scenario = \"corner\", storey = 3 }, \"long-side-middle\", "
      "{ scenario = \"long-side-middle\", storey = 3 }, { scenario = \"interior\", storey = 2 }]\n";
  const Scene s = ParseScene(text, "s.toml");
  const std::vector<ColumnRef>& r = s.protocol.remove;
  ASSERT_EQ(r.size(), 5u);
  const auto at = [](const ColumnRef& c) { return std::vector<int>{c.i, c.j, c.storey}; };
  EXPECT_EQ(at(r[0]), (std::vector<int>{0, 0, 1}));  // the ground storey's corner
  EXPECT_EQ(at(r[1]), (std::vector<int>{1, 0, 3}));  // the setback block's corner
  EXPECT_EQ(at(r[2]), (std::vector<int>{1, 0, 1}));  // 3 bays: index 3 / 2
  EXPECT_EQ(at(r[3]), (std::vector<int>{2, 0, 3}));  // block of 2 bays from line 1
  EXPECT_EQ(at(r[4]), (std::vector<int>{1, 1, 2}));
  // The corner column of the ground storey is at the plan's corner, the setback's at x = 4.
  EXPECT_EQ(s.nodes[s.elements[ColumnElements(s, 1, 0, 3)[0]].n0].x, Vec3(4.0, 0.0, 7.5));
  EXPECT_EQ(ColumnElements(s, 0, 0, 1).size(), 2u);
}

// A small irregular frame under gravity, G_d and Q: it stands (no NaN, small displacements,
// the joint loads symmetric about y), and the run file keeps the lists.
TEST(IrregularFrame, SmallFrameStandsUnderGravityAndTheRunFileKeepsTheLists) {
  Scene sc;
  sc.source_path = "<test>";
  FrameParams fp;
  fp.cells_x = 3;
  fp.cells_y = 1;
  fp.storeys = 2;
  fp.bays_x = {3.0, 5.0, 3.0};
  fp.bays_y = {4.0};
  fp.storey_heights = {4.5, 3.0};
  fp.alpha = 1.43;
  fp.setbacks = {FrameSetback{2, FrameBlock{1, 3, 0, 1}}};
  GenerateFrame(fp, sc);
  sc.simulation.global_damping = 5.0;
  sc.simulation.t_end = 0.02;
  sc.simulation.output_interval = 0.01;
  Simulation sim(sc, 1);
  const std::vector<Vec3> x0 = sim.model().nodes().x;
  RunStatic run;
  sim.FillRunStatic(run);
  const test::ScopedDir dir;
  const std::string path = dir.File("irregular.h5");
  {
    RunWriter writer(path, run);
    RunControl control;
    control.t_end = sc.simulation.t_end;
    control.output_interval = sc.simulation.output_interval;
    const RunResult r = RunSimulation(sim, &writer, control);
    writer.Close(r.status);
    ASSERT_EQ(r.exit_code, 0) << r.status;
  }
  std::string why;
  ASSERT_TRUE(sim.StateIsSane(100.0, &why)) << why;
  double max_disp = 0;
  for (std::size_t i = 0; i < x0.size(); ++i) {
    max_disp = std::max(max_disp, (sim.model().nodes().x[i] - x0[i]).norm());
  }
  EXPECT_GT(max_disp, 1e-6);  // it responds to gravity
  EXPECT_LT(max_disp, 5e-3);  // no more than a free fall of 0.02 s plus the columns' shortening
  const RunReader reader(path);
  const FrameParams& back = reader.Static().frame;
  EXPECT_EQ(back.bays_x, fp.bays_x);
  EXPECT_EQ(back.bays_y, fp.bays_y);
  EXPECT_EQ(back.storey_heights, fp.storey_heights);
  ASSERT_EQ(back.setbacks.size(), 1u);
  EXPECT_EQ(back.setbacks[0].from_storey, 2);
  EXPECT_EQ(back.setbacks[0].block.i0, 1);
  EXPECT_EQ(back.setbacks[0].block.i1, 3);
  EXPECT_EQ(back.setbacks[0].block.j1, 1);
}

}  // namespace
}  // namespace rubble
