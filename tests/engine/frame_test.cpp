// The paper's regular frame generator: counts, masses, loads, classification, look-ups.
#include "rubble/engine/frame.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <vector>

namespace rubble {
namespace {

// Sums of many lumped masses and forces against the closed-form totals.
constexpr double kSumRelTol = 1e-11;
// Coordinates and lengths built from exact grid arithmetic.
constexpr double kLengthTol = 1e-12;

Scene Generate(const FrameParams& p) {
  Scene scene;
  GenerateFrame(p, scene);
  return scene;
}

FrameParams Cells(int nx, int ny, int nz, double alpha) {
  FrameParams p;
  p.cells_x = nx;
  p.cells_y = ny;
  p.storeys = nz;
  p.alpha = alpha;
  return p;
}

// Counts from the construction: base nodes, column interiors, floor grids.
std::int64_t ExpectedNodes(const FrameParams& p, int nc, int nb) {
  const std::int64_t columns = (p.cells_x + 1) * (p.cells_y + 1);
  return columns + p.storeys * columns * (nc - 1) +
         static_cast<std::int64_t>(p.storeys) * (p.cells_x * nb + 1) * (p.cells_y * nb + 1);
}
std::int64_t ExpectedElements(const FrameParams& p, int nc, int nb) {
  const std::int64_t columns = (p.cells_x + 1) * (p.cells_y + 1);
  const std::int64_t gx = p.cells_x * nb + 1, gy = p.cells_y * nb + 1;
  return p.storeys * columns * nc + p.storeys * (gy * (gx - 1) + gx * (gy - 1));
}

// Structural mass (columns, beams, slabs, each counted once) plus the dead load on the floors.
double ExpectedMass(const FrameParams& p) {
  const FrameGeometry g = ComputeFrameGeometry(p);
  const double nx = p.cells_x, ny = p.cells_y, nz = p.storeys;
  const double columns = nz * (nx + 1) * (ny + 1) * p.H * g.b_c * g.h_c;
  const double beams = nz * ((ny + 1) * nx + (nx + 1) * ny) * p.L * g.b_b * g.h_b;
  const double floor_area = nz * nx * ny * p.L * p.L;
  const double slabs = floor_area * g.h_s;
  return p.concrete.density * (columns + beams + slabs) + p.dead_load * floor_area;
}

double TotalMass(const Scene& s) {
  double m = 0;
  for (const NodeRecord& n : s.nodes) m += *n.mass;
  return m;
}

TEST(FrameGeometry, SectionsFollowAlphaLambdaDelta) {
  FrameParams p = Cells(4, 4, 4, 0.6);
  const FrameGeometry g = ComputeFrameGeometry(p);
  EXPECT_NEAR(g.h_c, 0.6 * 0.1 * 3.0, kLengthTol);
  EXPECT_NEAR(g.b_c, g.h_c, kLengthTol);
  EXPECT_NEAR(g.h_b, 0.6 * 0.1 * 4.0, kLengthTol);
  EXPECT_NEAR(g.b_b, 2.0 / 3.0 * g.h_b, kLengthTol);
  EXPECT_NEAR(g.h_s, 0.6 * 0.02 * 4.0, kLengthTol);
  EXPECT_EQ(g.n_column, 17);  // round(3 / 0.18) = round(16.7)
  EXPECT_EQ(g.n_beam, 17);    // round(4 / 0.24)
  EXPECT_NEAR(g.L_s, 4.0 / 17, kLengthTol);
}

TEST(FrameGeometry, MeshCountsCanBeOverriddenAndAreAtLeastOne) {
  FrameParams p = Cells(1, 1, 1, 1.0);
  p.n_column = 3;
  p.n_beam = 5;
  FrameGeometry g = ComputeFrameGeometry(p);
  EXPECT_EQ(g.n_column, 3);
  EXPECT_EQ(g.n_beam, 5);
  p = Cells(1, 1, 1, 20.0);  // h larger than the span: still one element
  g = ComputeFrameGeometry(p);
  EXPECT_EQ(g.n_column, 1);
  EXPECT_EQ(g.n_beam, 1);
  const Scene s = Generate(p);
  EXPECT_EQ(static_cast<std::int64_t>(s.nodes.size()), ExpectedNodes(p, 1, 1));
  EXPECT_EQ(static_cast<std::int64_t>(s.elements.size()), ExpectedElements(p, 1, 1));
}

TEST(GenerateFrame, OneCellCountsMatchFormulas) {
  const FrameParams p = Cells(1, 1, 1, 1.0);  // n_c = n_b = 10
  const Scene s = Generate(p);
  EXPECT_EQ(s.nodes.size(), 4u + 4u * 9u + 11u * 11u);
  EXPECT_EQ(s.elements.size(), 4u * 10u + 2u * 11u * 10u);
  const FrameGeometry g = ComputeFrameGeometry(p);
  EXPECT_EQ(static_cast<std::int64_t>(s.nodes.size()), g.node_count);
  EXPECT_EQ(static_cast<std::int64_t>(s.elements.size()), g.element_count);
  ASSERT_TRUE(s.frame.has_value());
  EXPECT_EQ(s.frame->alpha, 1.0);
}

TEST(GenerateFrame, PaperFrameAtAlpha06HasAbout20kNodesAnd40kElements) {
  const FrameParams p = Cells(4, 4, 4, 0.6);
  const Scene s = Generate(p);
  EXPECT_EQ(static_cast<std::int64_t>(s.nodes.size()), ExpectedNodes(p, 17, 17));
  EXPECT_EQ(static_cast<std::int64_t>(s.elements.size()), ExpectedElements(p, 17, 17));
  EXPECT_EQ(s.nodes.size(), 20669u);
  EXPECT_EQ(s.elements.size(), 39236u);
}

TEST(GenerateFrame, NodeIdsAreIndices) {
  const Scene s = Generate(Cells(2, 1, 2, 1.0));
  for (std::size_t k = 0; k < s.nodes.size(); ++k) EXPECT_EQ(s.nodes[k].id, std::int64_t(k));
}

TEST(GenerateFrame, TotalMassIsStructurePlusDeadLoad) {
  for (double alpha : {0.6, 1.0, 1.43}) {
    const FrameParams p = Cells(4, 4, 4, alpha);
    const Scene s = Generate(p);
    const double expected = ExpectedMass(p);
    EXPECT_NEAR(TotalMass(s), expected, kSumRelTol * expected) << "alpha " << alpha;
  }
  // Asymmetric cell counts and overridden meshes.
  FrameParams p = Cells(3, 2, 2, 0.8);
  p.n_column = 4;
  p.n_beam = 6;
  const double expected = ExpectedMass(p);
  EXPECT_NEAR(TotalMass(Generate(p)), expected, kSumRelTol * expected);
}

TEST(GenerateFrame, NodeMassesFollowEquationOne) {
  const FrameParams p = Cells(1, 1, 1, 1.0);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const Scene s = Generate(p);
  const double rho = p.concrete.density;
  const double column_element = rho * g.b_c * g.h_c * g.L_c;
  const double portion = rho * g.L_s * g.L_s * g.h_s;
  const double cell = g.L_s * g.L_s;
  for (const NodeRecord& n : s.nodes) {
    if (n.kind == MemberKind::kSlab) {
      // Four slab portions, four quarter cells of dead load; slab elements carry no mass.
      EXPECT_NEAR(*n.mass, portion + p.dead_load * cell, 1e-9);
    } else if (n.kind == MemberKind::kColumn && n.storey >= 0 && n.x.z() < p.H - 1e-9) {
      EXPECT_NEAR(*n.mass, (n.x.z() == 0.0 ? 0.5 : 1.0) * column_element, 1e-9);
    }
  }
}

// frame.slab_mass = "elements" reads Eq. (1) literally: every slab element (section L_s x h_s,
// length L_s) lumps half its mass on each end, so a slab node gets two portions (four half
// elements) instead of four quarter portions, the dead load is unchanged, and the floor's slab
// mass grows by the ratio of slab elements to cells, 2 (n_b - 1) n_b / n_b^2 per panel.
TEST(GenerateFrame, SlabMassReadings) {
  FrameParams p = Cells(2, 1, 1, 1.0);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const Scene portions = Generate(p);
  p.slab_mass = SlabMass::kElements;
  const Scene elements = Generate(p);
  ASSERT_EQ(portions.nodes.size(), elements.nodes.size());
  const double portion = p.concrete.density * g.L_s * g.L_s * g.h_s;
  const double cell = g.L_s * g.L_s;
  double added = 0.0;
  for (std::size_t n = 0; n < portions.nodes.size(); ++n) {
    const NodeRecord& node = elements.nodes[n];
    if (node.kind == MemberKind::kSlab) {
      EXPECT_NEAR(*node.mass, 2.0 * portion + p.dead_load * cell, 1e-9) << "node " << n;
    }
    added += *node.mass - *portions.nodes[n].mass;
  }
  const int nb = g.n_beam;
  const double panels = p.cells_x * p.cells_y * p.storeys;
  const double slab_elements = panels * 2.0 * nb * (nb - 1);
  const double cells = panels * nb * nb;
  EXPECT_NEAR(added, (slab_elements - cells) * portion, 1e-9 * cells * portion);
}

TEST(GenerateFrame, LiveLoadIsQTimesFloorAreaDownwards) {
  const FrameParams p = Cells(4, 4, 4, 0.6);
  const Scene s = Generate(p);
  Vec3 total = Vec3::Zero();
  for (const LoadRecord& l : s.loads) {
    EXPECT_EQ(l.force.x(), 0.0);
    EXPECT_EQ(l.force.y(), 0.0);
    EXPECT_LT(l.force.z(), 0.0);
    EXPECT_EQ(l.moment, Vec3::Zero());
    EXPECT_NEAR(s.nodes[l.node].x.z(), s.nodes[l.node].storey * p.H, kLengthTol);
    total += l.force;
  }
  const double floor_area = 4 * 4 * 4 * p.L * p.L;
  EXPECT_NEAR(total.z(), -p.live_load * floor_area, kSumRelTol * p.live_load * floor_area);
  EXPECT_EQ(s.loads.size(), 4u * 69u * 69u);  // every floor node

  FrameParams no_live = p;
  no_live.live_load = 0;
  EXPECT_TRUE(Generate(no_live).loads.empty());
}

TEST(GenerateFrame, BaseNodesAndOnlyThemAreClamped) {
  const FrameParams p = Cells(4, 3, 2, 1.0);
  const Scene s = Generate(p);
  int clamped = 0;
  for (const NodeRecord& n : s.nodes) {
    if (n.x.z() == 0.0) {
      EXPECT_EQ(n.support, Support::kClamped);
      EXPECT_EQ(n.kind, MemberKind::kColumn);
      EXPECT_EQ(n.storey, 0);
      ++clamped;
    } else {
      EXPECT_EQ(n.support, Support::kFree);
    }
  }
  EXPECT_EQ(clamped, 5 * 4);
}

TEST(GenerateFrame, ElementLengthsPositiveAndSectionsNearlyCubic) {
  for (double alpha : {0.6, 1.0, 1.43}) {
    const FrameParams p = Cells(2, 2, 2, alpha);
    const FrameGeometry g = ComputeFrameGeometry(p);
    const Scene s = Generate(p);
    for (const ElementRecord& e : s.elements) {
      const double length = (s.nodes[e.n1].x - s.nodes[e.n0].x).norm();
      ASSERT_GT(length, 0.0);
      const Section& sec = s.sections[e.section];
      if (e.kind == MemberKind::kColumn) {
        EXPECT_NEAR(length, g.L_c, kLengthTol);
        // round() leaves h / L within 1 +- 1 / (2 n).
        EXPECT_NEAR(sec.h / length, 1.0, 0.5 / g.n_column + 1e-12);
      } else {
        EXPECT_NEAR(length, g.L_s, kLengthTol);
        if (e.kind == MemberKind::kBeam) {
          EXPECT_NEAR(sec.h / length, 1.0, 0.5 / g.n_beam + 1e-12);
        }
      }
    }
  }
}

TEST(GenerateFrame, SectionsUsePaperHypothesisAndReinforcement) {
  const FrameParams p = Cells(1, 1, 1, 0.6);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const Scene s = Generate(p);
  ASSERT_EQ(s.sections.size(), 3u);
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].name, "concrete");
  EXPECT_EQ(s.materials[0].E, 30e9);
  const struct {
    double b, h, rho, t_s;
  } expected[3] = {{g.b_c, g.h_c, p.rho_c, 3.0 / 8.0},
                   {g.b_b, g.h_b, p.rho_b, 0.5},
                   {g.L_s, g.h_s, p.rho_s, 0.5}};
  for (int k = 0; k < 3; ++k) {
    const Section& sec = s.sections[k];
    const auto& x = expected[k];
    EXPECT_DOUBLE_EQ(sec.A, x.b * x.h);
    EXPECT_DOUBLE_EQ(sec.Iy, x.b * x.h * x.h * x.h / 12.0);
    EXPECT_EQ(sec.Iz, sec.Iy);  // I_eta = I_xi
    EXPECT_DOUBLE_EQ(sec.J, RectangleTorsionConstant(x.b, x.h));
    EXPECT_EQ(sec.rho_s, x.rho);
    EXPECT_EQ(sec.t_s, x.t_s);
  }
  for (const ElementRecord& e : s.elements) {
    EXPECT_EQ(e.section, static_cast<int>(e.kind));  // column 0, beam 1, slab 2
  }
}

TEST(GenerateFrame, ClassificationIsConsistent) {
  const FrameParams p = Cells(3, 2, 2, 1.0);  // n_b = n_c = 10
  const int nb = 10, nc = 10;
  const Scene s = Generate(p);
  std::map<int, int> panel_nodes;
  std::map<MemberKind, int> kinds;
  for (const NodeRecord& n : s.nodes) {
    ++kinds[n.kind];
    const double floor_z = n.storey * p.H;
    const bool on_floor = n.storey >= 1 && std::abs(n.x.z() - floor_z) < kLengthTol;
    if (n.kind == MemberKind::kSlab) {
      ASSERT_TRUE(on_floor);
      ASSERT_GE(n.panel, 0);
      const int ix = static_cast<int>(n.x.x() / p.L), iy = static_cast<int>(n.x.y() / p.L);
      EXPECT_EQ(n.panel, (n.storey - 1) * 3 * 2 + iy * 3 + ix);
      ++panel_nodes[n.panel];
    } else {
      EXPECT_EQ(n.panel, -1);
    }
    if (n.kind == MemberKind::kColumn && !on_floor && n.storey > 0) {
      // Column interior node: strictly inside its storey.
      EXPECT_GT(n.x.z(), (n.storey - 1) * p.H);
      EXPECT_LT(n.x.z(), n.storey * p.H);
    }
    if (n.kind == MemberKind::kBeam) {
      ASSERT_TRUE(on_floor);
    }
  }
  EXPECT_EQ(static_cast<int>(panel_nodes.size()), 3 * 2 * 2);
  for (const auto& [panel, count] : panel_nodes) EXPECT_EQ(count, (nb - 1) * (nb - 1));
  const int columns = 4 * 3;
  EXPECT_EQ(kinds[MemberKind::kColumn], columns + 2 * columns * (nc - 1) + 2 * columns);
  // Beam nodes per floor: grid points on beam lines minus the joints.
  const int gx = 3 * nb + 1, gy = 2 * nb + 1;
  const int on_lines = 3 * gx + 4 * gy - columns;  // 3 lines y = const, 4 lines x = const
  EXPECT_EQ(kinds[MemberKind::kBeam], 2 * (on_lines - columns));

  std::map<MemberKind, int> element_kinds;
  for (const ElementRecord& e : s.elements) {
    ++element_kinds[e.kind];
    const NodeRecord& a = s.nodes[e.n0];
    const NodeRecord& b = s.nodes[e.n1];
    if (e.kind == MemberKind::kColumn) {
      EXPECT_GE(std::min(a.x.z(), b.x.z()), (e.storey - 1) * p.H - kLengthTol);
      EXPECT_LE(std::max(a.x.z(), b.x.z()), e.storey * p.H + kLengthTol);
    } else {
      EXPECT_NEAR(a.x.z(), e.storey * p.H, kLengthTol);
      EXPECT_NEAR(b.x.z(), e.storey * p.H, kLengthTol);
    }
    if (e.kind == MemberKind::kBeam) {
      EXPECT_NE(a.kind, MemberKind::kSlab);
      EXPECT_NE(b.kind, MemberKind::kSlab);
    }
  }
  EXPECT_EQ(element_kinds[MemberKind::kColumn], 2 * columns * nc);
  EXPECT_EQ(element_kinds[MemberKind::kBeam], 2 * (3 * gx - 3 + 4 * (gy - 1)));
  EXPECT_EQ(element_kinds[MemberKind::kBeam] + element_kinds[MemberKind::kSlab],
            2 * (gy * (gx - 1) + gx * (gy - 1)));
}

TEST(GenerateFrame, RadiiAre045OfShortestConnectedElement) {
  const FrameParams p = Cells(2, 2, 2, 0.7);
  const Scene s = Generate(p);
  std::vector<double> shortest(s.nodes.size(), kInf);
  for (const ElementRecord& e : s.elements) {
    const double length = (s.nodes[e.n1].x - s.nodes[e.n0].x).norm();
    shortest[e.n0] = std::min(shortest[e.n0], length);
    shortest[e.n1] = std::min(shortest[e.n1], length);
  }
  for (std::size_t k = 0; k < s.nodes.size(); ++k) {
    ASSERT_LT(shortest[k], kInf) << "node " << k << " has no element";
    EXPECT_NEAR(*s.nodes[k].radius, 0.45 * shortest[k], kLengthTol);
  }
}

TEST(ColumnElements, FindsTheStoreySegmentBottomToTop) {
  const FrameParams p = Cells(4, 4, 4, 1.0);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const Scene s = Generate(p);
  const std::vector<int> elements = ColumnElements(s, 2, 0, 1);
  ASSERT_EQ(static_cast<int>(elements.size()), g.n_column);
  double z = 0.0;
  for (int e : elements) {
    const ElementRecord& el = s.elements[e];
    EXPECT_EQ(el.kind, MemberKind::kColumn);
    EXPECT_EQ(el.storey, 1);
    const Vec3& a = s.nodes[el.n0].x;
    const Vec3& b = s.nodes[el.n1].x;
    EXPECT_NEAR(a.x(), 2 * p.L, kLengthTol);
    EXPECT_NEAR(a.y(), 0.0, kLengthTol);
    EXPECT_NEAR(std::min(a.z(), b.z()), z, 1e-9);
    z = std::max(a.z(), b.z());
  }
  EXPECT_NEAR(z, p.H, 1e-9);

  const std::vector<int> nodes = ColumnNodes(s, 2, 0, 1);
  ASSERT_EQ(static_cast<int>(nodes.size()), g.n_column + 1);
  EXPECT_EQ(s.nodes[nodes.front()].support, Support::kClamped);
  EXPECT_NEAR(s.nodes[nodes.back()].x.z(), p.H, kLengthTol);
  EXPECT_EQ(s.elements[elements.front()].n0, nodes[0]);

  // A top-storey corner column, and the look-up after the column was removed.
  EXPECT_EQ(static_cast<int>(ColumnElements(s, 4, 4, 4).size()), g.n_column);
  Scene edited = s;
  std::vector<ElementRecord> kept;
  std::set<int> removed(elements.begin(), elements.end());
  for (std::size_t e = 0; e < edited.elements.size(); ++e) {
    if (!removed.count(static_cast<int>(e))) kept.push_back(edited.elements[e]);
  }
  edited.elements = kept;
  EXPECT_TRUE(ColumnElements(edited, 2, 0, 1).empty());
  EXPECT_EQ(ColumnNodes(edited, 2, 0, 1).size(), nodes.size());
}

TEST(ColumnElements, RejectsPositionsOutsideTheFrame) {
  const Scene s = Generate(Cells(1, 1, 1, 1.0));
  EXPECT_THROW(ColumnElements(s, 2, 0, 1), InputError);
  EXPECT_THROW(ColumnElements(s, 0, -1, 1), InputError);
  EXPECT_THROW(ColumnElements(s, 0, 0, 0), InputError);
  EXPECT_THROW(ColumnNodes(s, 0, 0, 2), InputError);
  EXPECT_THROW(ColumnElements(Scene{}, 0, 0, 1), InputError);
}

TEST(ValidateFrameParams, RejectsOutOfRangeParameters) {
  const auto expect_error = [](FrameParams p, const std::string& key, const std::string& value) {
    Scene scene;
    scene.source_path = "f.toml";
    try {
      GenerateFrame(p, scene);
      ADD_FAILURE() << "no error for " << key;
    } catch (const InputError& e) {
      EXPECT_EQ(
          std::string(e.what()).rfind("f.toml: key '" + key + "': value '" + value + "': ", 0), 0u)
          << e.what();
    }
  };
  FrameParams p;
  p.alpha = 0;
  expect_error(p, "frame.alpha", "0");
  p = FrameParams{};
  p.alpha = -0.5;
  expect_error(p, "frame.alpha", "-0.5");
  p = FrameParams{};
  p.cells_y = 0;
  expect_error(p, "frame.cells", "[4, 0, 4]");
  p = FrameParams{};
  p.L = std::nan("");
  expect_error(p, "frame.L", "nan");
  p = FrameParams{};
  p.rho_b = 1.0;
  expect_error(p, "frame.rho_b", "1");
  p = FrameParams{};
  p.dead_load = -1;
  expect_error(p, "frame.dead_load", "-1");
  p = FrameParams{};
  p.n_beam = -2;
  expect_error(p, "frame.n_beam", "-2");
  p = FrameParams{};
  p.concrete.E = 0;
  expect_error(p, "frame.concrete.E", "0");
  p = FrameParams{};
  p.alpha = 1e-4;  // about 1e10 nodes
  expect_error(p, "frame", "alpha = " + FormatNumber(1e-4) + ", cells = [4, 4, 4]");
}

TEST(RectangleTorsionConstant, MatchesSaintVenantSeries) {
  // J = a c^3 / 3 (1 - 192 c / (pi^5 a) sum_{n odd} tanh(n pi a / (2 c)) / n^5), a >= c.
  for (double ratio : {1.0, 1.5, 2.0, 4.0, 10.0}) {
    const double a = ratio, c = 1.0;
    double sum = 0;
    for (int n = 1; n < 200; n += 2) sum += std::tanh(n * kPi * a / (2 * c)) / std::pow(n, 5);
    const double series = a * c * c * c / 3.0 * (1.0 - 192.0 * c / (std::pow(kPi, 5) * a) * sum);
    EXPECT_NEAR(RectangleTorsionConstant(a, c), series, 5e-3 * series) << "a/c " << ratio;
    EXPECT_EQ(RectangleTorsionConstant(a, c), RectangleTorsionConstant(c, a));
  }
}

}  // namespace
}  // namespace rubble
