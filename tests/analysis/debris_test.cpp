// The debris field on hand-made runs whose answer is known: footprint, mass outside, reach,
// pile height and the plan mass map, directly and through AnalyzeRun / `rubble analyze`.
#include "rubble/analysis/debris.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <utility>

#include "analysis/test_runs.hpp"
#include "common/test_files.hpp"
#include "rubble/analysis/report.hpp"

namespace rubble::analysis {
namespace {

using rubble::test::ReadText;
using rubble::test::ScopedDir;
using testing::MakeFrame;
using testing::RunBuilder;

constexpr double kTol = 1e-12;

// A frame of 2 x 1 cells, L = 4 m: footprint [0, 8] x [0, 4]. Standing: a clamped sphere at
// the origin tied to one 9 m up (100 kg each; not debris, however high). Debris (0.5 m cells
// from the grid origin (-1, -2)):
//   A (10 kg) and B (6 kg) joined, at (1.25, 1.25) and (1.4, 1.1), on the ground: cell (4, 6);
//   C (4 kg, r = 0.2) on B at z = 0.6: the pile top, 0.8 m; cell (4, 6) too;
//   F (1 kg) on the footprint's corner (8, 4): inside, cell (18, 11) (on the grid's top edge);
//   D (5 kg) at (11, 2): 3 m beyond x = 8, the farthest; cell (23, 8) (its centre is on the
//     grid's last edge);
//   E (2 kg) at (-1, -2): sqrt(5) m from the corner (0, 0); cell (0, 0).
// M_tot = 228 kg, debris 28 kg, outside 7 kg.
struct DebrisScene {
  RunStatic run;
  std::vector<double> failure_time;
  int a = -1, b = -1, c = -1, d = -1, e = -1, f = -1;
  explicit DebrisScene(bool with_outside = true) {
    RunBuilder builder;
    FrameParams p;
    p.cells_x = 2;
    p.cells_y = 1;
    p.storeys = 3;
    p.L = 4;
    p.H = 3;
    builder.SetFrame(p);
    const int base = builder.AddNode({0, 0, 0.2}, 100, 0.2, Support::kClamped);
    const int top = builder.AddNode({0, 0, 9.0}, 100, 0.2);
    builder.AddElement(base, top);
    a = builder.AddNode({1.25, 1.25, 0.2}, 10, 0.2);
    b = builder.AddNode({1.4, 1.1, 0.2}, 6, 0.2);
    builder.AddElement(a, b);
    c = builder.AddNode({1.4, 1.1, 0.6}, 4, 0.2);
    f = builder.AddNode({8, 4, 0.2}, 1, 0.2);
    if (with_outside) {
      d = builder.AddNode({11, 2, 0.15}, 5, 0.15);
      e = builder.AddNode({-1, -2, 0.15}, 2, 0.15);
    }
    run = builder.Build();
    failure_time.assign(run.NumElements(), kInf);
  }
  Frame Final() const { return MakeFrame(run, 1.0, failure_time); }
  FragmentSet Fragments(const Frame& frame) const {
    const Components comp = FindComponents(run, frame.failure_time, frame.time);
    return FindFragments(run.mass, run.radius, comp, frame.position, frame.velocity, {});
  }
  void Write(const std::string& path) const {
    RunWriter w(path, run);
    w.Append(MakeFrame(run, 0.0, failure_time));
    w.Append(Final());
    w.Close("completed");
  }
};

double GridMass(const DebrisGrid& g) {
  return std::accumulate(g.mass_per_area.begin(), g.mass_per_area.end(), 0.0) * g.cell * g.cell;
}

TEST(Footprint, FrameRectangleAndDistance) {
  const DebrisScene scene;
  const Footprint fp = FindFootprint(scene.run);
  EXPECT_EQ(fp.basis, "frame");
  EXPECT_EQ(fp.x_min, 0);
  EXPECT_EQ(fp.y_min, 0);
  EXPECT_EQ(fp.x_max, 8);
  EXPECT_EQ(fp.y_max, 4);
  EXPECT_EQ(fp.Distance(4, 2), 0);
  EXPECT_EQ(fp.Distance(8, 4), 0);  // on the corner: inside
  EXPECT_NEAR(fp.Distance(11, 2), 3, kTol);
  EXPECT_NEAR(fp.Distance(-3, -4), 5, kTol);  // diagonal from the corner (0, 0)
  EXPECT_NEAR(fp.Distance(5, 6.5), 2.5, kTol);
}

TEST(Footprint, ExplicitSceneIsTheBoundingRectangleOfInitialCentres) {
  RunBuilder builder;
  builder.AddNode({-1, 2, 0}, 1, 0.1, Support::kClamped);
  builder.AddNode({5, -3, 0}, 1, 0.1, Support::kClamped);
  builder.AddNode({2, 7, 4}, 1);
  const Footprint fp = FindFootprint(builder.Build());
  EXPECT_EQ(fp.basis, "initial positions");
  EXPECT_EQ(fp.x_min, -1);
  EXPECT_EQ(fp.x_max, 5);
  EXPECT_EQ(fp.y_min, -3);
  EXPECT_EQ(fp.y_max, 7);
}

TEST(DebrisField, KnownMassOutsideReachPileAndGrid) {
  const DebrisScene scene;
  const Frame frame = scene.Final();
  const DebrisField d = ComputeDebrisField(scene.run, frame.position, scene.Fragments(frame));
  EXPECT_EQ(d.spheres, 6);
  EXPECT_NEAR(d.mass, 28, kTol);
  EXPECT_NEAR(d.total_mass, 228, kTol);
  EXPECT_EQ(d.spheres_outside, 2);
  EXPECT_NEAR(d.mass_outside, 7, kTol);
  EXPECT_NEAR(d.max_distance_outside, 3, kTol);
  EXPECT_EQ(d.farthest_node, scene.d);
  // Exclusion zones of 0.5, 1, 2 and 5 m: D (5 kg, 3 m out) and E (2 kg, sqrt 5 m out).
  const double beyond[] = {7, 7, 7, 0};
  for (std::size_t k = 0; k < kNumDebrisMargins; ++k) {
    EXPECT_NEAR(d.mass_beyond[k], beyond[k], kTol) << kDebrisMargins[k] << " m";
  }
  EXPECT_NEAR(d.pile_height, 0.8, kTol);  // C's top; the standing sphere at 9 m is no debris
  EXPECT_EQ(d.pile_top_node, scene.c);
  EXPECT_EQ(d.moving_fragments, 0);
  EXPECT_EQ(d.rest_pile_height, d.pile_height);  // everything at rest
  EXPECT_EQ(d.rest_pile_top_node, scene.c);

  const DebrisGrid& g = d.grid;
  EXPECT_EQ(g.cell, 0.5);
  EXPECT_EQ(g.origin_x, -1);
  EXPECT_EQ(g.origin_y, -2);
  ASSERT_EQ(g.nx, 24);  // x from -1 to 11
  ASSERT_EQ(g.ny, 12);  // y from -2 to 4
  ASSERT_EQ(g.mass_per_area.size(), 24u * 12u);
  EXPECT_NEAR(g.At(4, 6), 20 / 0.25, kTol);   // A + B + C
  EXPECT_NEAR(g.At(18, 11), 1 / 0.25, kTol);  // F: y = 4 is the grid's top edge
  EXPECT_NEAR(g.At(23, 8), 5 / 0.25, kTol);   // D
  EXPECT_NEAR(g.At(0, 0), 2 / 0.25, kTol);    // E
  int nonzero = 0;
  for (double v : g.mass_per_area) nonzero += v != 0 ? 1 : 0;
  EXPECT_EQ(nonzero, 4);
  EXPECT_NEAR(GridMass(g), 28, kTol);
  EXPECT_NEAR(g.MaxValue(), 80, kTol);
}

TEST(DebrisField, NothingOutsideTheFootprint) {
  const DebrisScene scene(/*with_outside=*/false);
  const Frame frame = scene.Final();
  const DebrisField d = ComputeDebrisField(scene.run, frame.position, scene.Fragments(frame));
  EXPECT_EQ(d.spheres, 4);
  EXPECT_EQ(d.spheres_outside, 0);
  EXPECT_EQ(d.mass_outside, 0);
  EXPECT_EQ(d.max_distance_outside, 0);
  for (const double m : d.mass_beyond) EXPECT_EQ(m, 0);
  EXPECT_EQ(d.farthest_node, -1);
  EXPECT_NEAR(d.pile_height, 0.8, kTol);
  // The grid is the footprint's: 16 x 8 cells from the origin.
  EXPECT_EQ(d.grid.origin_x, 0);
  EXPECT_EQ(d.grid.origin_y, 0);
  EXPECT_EQ(d.grid.nx, 16);
  EXPECT_EQ(d.grid.ny, 8);
  EXPECT_NEAR(d.grid.At(2, 2), 20 / 0.25, kTol);  // A, B, C: x in [1, 1.5), y in [1, 1.5)
  EXPECT_NEAR(GridMass(d.grid), 21, kTol);
}

TEST(DebrisField, MovedDebrisOfAnExplicitSceneAndNoDebris) {
  // Footprint [0, 6] x [0, 3] from the initial centres; the free sphere lands at x = 7.
  RunBuilder builder;
  builder.AddNode({0, 0, 0.1}, 50, 0.1, Support::kClamped);
  builder.AddNode({6, 3, 0.1}, 50, 0.1, Support::kClamped);
  const int free = builder.AddNode({3, 1.5, 3}, 8, 0.25);
  const RunStatic run = builder.Build();
  Frame frame = MakeFrame(run, 1.0, {});
  const auto fragments = [&](const Frame& f) {
    const Components comp = FindComponents(run, f.failure_time, f.time);
    return FindFragments(run.mass, run.radius, comp, f.position, f.velocity, {});
  };
  // In the air, falling, over the footprint: the pile top is its top, and it is not at rest.
  frame.velocity[static_cast<std::size_t>(free)] = Vec3(0, 0, -2);
  DebrisField d = ComputeDebrisField(run, frame.position, fragments(frame));
  EXPECT_NEAR(d.pile_height, 3.25, kTol);
  EXPECT_EQ(d.moving_fragments, 1);
  EXPECT_NEAR(d.moving_mass, 8, kTol);
  EXPECT_TRUE(std::isnan(d.rest_pile_height));  // the one fragment is moving
  EXPECT_EQ(d.rest_pile_top_node, -1);
  EXPECT_EQ(d.spheres_outside, 0);

  frame.position[static_cast<std::size_t>(free)] = Vec3(7, 1.5, 0.25);
  frame.velocity[static_cast<std::size_t>(free)] = Vec3::Zero();
  d = ComputeDebrisField(run, frame.position, fragments(frame), {2.0});
  EXPECT_EQ(d.footprint.basis, "initial positions");
  EXPECT_NEAR(d.max_distance_outside, 1, kTol);
  EXPECT_NEAR(d.mass_outside, 8, kTol);
  EXPECT_NEAR(d.pile_height, 0.5, kTol);
  EXPECT_NEAR(d.rest_pile_height, 0.5, kTol);
  EXPECT_EQ(d.moving_fragments, 0);
  EXPECT_EQ(d.grid.cell, 2);
  EXPECT_EQ(d.grid.nx, 4);  // [0, 8) holds x = 7
  EXPECT_EQ(d.grid.ny, 2);
  EXPECT_NEAR(d.grid.At(3, 0), 8 / 4.0, kTol);

  // Every sphere supported: no debris, no pile.
  RunBuilder standing;
  standing.AddNode({0, 0, 0.1}, 50, 0.1, Support::kClamped);
  standing.AddNode({2, 0, 0.1}, 50, 0.1, Support::kPinned);
  const RunStatic none = standing.Build();
  const Frame still = MakeFrame(none, 1.0, {});
  const Components comp = FindComponents(none, still.failure_time, still.time);
  const DebrisField empty = ComputeDebrisField(
      none, still.position,
      FindFragments(none.mass, none.radius, comp, still.position, still.velocity, {}));
  EXPECT_EQ(empty.spheres, 0);
  EXPECT_EQ(empty.mass, 0);
  EXPECT_EQ(empty.max_distance_outside, 0);
  EXPECT_TRUE(std::isnan(empty.pile_height));
  EXPECT_EQ(empty.pile_top_node, -1);
  EXPECT_EQ(empty.grid.nx, 4);  // [0, 2] x [0, 0] on 0.5 m cells: 4 x 1
  EXPECT_EQ(empty.grid.ny, 1);
  EXPECT_EQ(empty.grid.MaxValue(), 0);
}

TEST(DebrisField, FarDebrisCoarsensTheGridAndKeepsTheMass) {
  DebrisScene scene;
  Frame frame = scene.Final();
  frame.position[static_cast<std::size_t>(scene.d)] = Vec3(2000, 2000, 0.15);
  const DebrisField d = ComputeDebrisField(scene.run, frame.position, scene.Fragments(frame));
  EXPECT_EQ(d.requested_cell, 0.5);
  // x from -1 (E) to 2000, y from -2 to 2000: 0.5 m needs 4002 x 4004 cells, 1 m 2001 x 2002,
  // 2 m 1001 x 1001 (x, y from -2), all over 10^6; 4 m fits with 501 x 501 from (-4, -4).
  EXPECT_EQ(d.grid.cell, 4);
  EXPECT_EQ(d.grid.nx, 501);
  EXPECT_EQ(d.grid.ny, 501);
  EXPECT_EQ(d.grid.origin_x, -4);
  EXPECT_EQ(d.grid.origin_y, -4);
  EXPECT_NEAR(GridMass(d.grid), 28, 1e-9);
  EXPECT_NEAR(d.max_distance_outside, std::hypot(1992.0, 1996.0), 1e-9);
}

TEST(DebrisField, BadCellIsAnInputError) {
  const DebrisScene scene;
  const Frame frame = scene.Final();
  const FragmentSet set = scene.Fragments(frame);
  for (const double cell : {0.0, -1.0, std::nan(""), kInf}) {
    EXPECT_THROW(ComputeDebrisField(scene.run, frame.position, set, {cell}), InputError) << cell;
    AnalyzeOptions options;
    options.debris.cell = cell;
    EXPECT_THROW(options.Validate(), InputError) << cell;
  }
}

TEST(DebrisField, InTheReportAndItsJson) {
  const ScopedDir dir;
  const DebrisScene scene;
  const std::string path = dir.File("debris.h5");
  scene.Write(path);
  const AnalysisReport r = AnalyzeRun(path);
  EXPECT_NEAR(r.debris.mass_outside, 7, kTol);
  std::ostringstream json;
  WriteReportJson(r, json);
  const auto j = nlohmann::json::parse(json.str());
  const auto& d = j.at("debris");
  EXPECT_EQ(d.at("spheres"), 6);
  EXPECT_NEAR(d.at("mass_kg").get<double>(), 28, kTol);
  EXPECT_NEAR(d.at("mass_outside_kg").get<double>(), 7, kTol);
  EXPECT_NEAR(d.at("mass_outside_fraction_of_total").get<double>(), 7.0 / 228, kTol);
  EXPECT_NEAR(d.at("mass_outside_fraction_of_debris").get<double>(), 0.25, kTol);
  EXPECT_NEAR(d.at("max_distance_outside_m").get<double>(), 3, kTol);
  EXPECT_EQ(d.at("farthest_node"), scene.d);
  EXPECT_NEAR(d.at("pile_height_m").get<double>(), 0.8, kTol);
  EXPECT_EQ(d.at("pile_top_node"), scene.c);
  EXPECT_NEAR(d.at("rest_pile_height_m").get<double>(), 0.8, kTol);
  EXPECT_EQ(d.at("moving_fragments"), 0);
  EXPECT_EQ(d.at("footprint").at("basis"), "frame");
  EXPECT_EQ(d.at("footprint").at("x_max_m"), 8);
  const auto& g = d.at("grid");
  EXPECT_EQ(g.at("origin_x_m"), -1);
  EXPECT_EQ(g.at("origin_y_m"), -2);
  EXPECT_EQ(g.at("cell_m"), 0.5);
  EXPECT_EQ(g.at("nx"), 24);
  EXPECT_EQ(g.at("ny"), 12);
  const auto values = g.at("mass_per_m2").get<std::vector<double>>();
  ASSERT_EQ(values.size(), 24u * 12u);
  EXPECT_NEAR(values[6 * 24 + 4], 80, kTol);  // row-major: j * nx + i
  EXPECT_NEAR(values[8 * 24 + 23], 20, kTol);
  EXPECT_EQ(j.at("options").at("debris_cell"), 0.5);
  EXPECT_NE(FormatSummary(r).find("pile height 0.8 m"), std::string::npos) << FormatSummary(r);
}

int RunAnalyze(const ScopedDir& dir, const std::string& args, std::string* err) {
  const std::string out_path = dir.File("stdout.txt"), err_path = dir.File("stderr.txt");
  const std::string cmd = std::string("'") + RUBBLE_BINARY + "' analyze " + args + " >'" +
                          out_path + "' 2>'" + err_path + "'";
  const int status = std::system(cmd.c_str());
  if (err) *err = ReadText(err_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(DebrisField, CommandLineCellOption) {
  const ScopedDir dir;
  const DebrisScene scene;
  const std::string path = dir.File("debris.h5"), json = dir.File("report.json");
  scene.Write(path);
  std::string err;
  ASSERT_EQ(RunAnalyze(dir, "'" + path + "' --debris-cell 2 --json '" + json + "'", &err), 0)
      << err;
  const auto j = nlohmann::json::parse(ReadText(json));
  EXPECT_EQ(j.at("debris").at("grid").at("cell_m"), 2);
  EXPECT_EQ(j.at("debris").at("grid").at("nx"), 7);  // x from -2 to 12 (D at 11)
  EXPECT_EQ(j.at("debris").at("grid").at("ny"), 3);  // y from -2 to 4
  for (const char* bad : {"0", "-1", "nan"}) {
    EXPECT_EQ(RunAnalyze(dir, "'" + path + "' --debris-cell " + bad, &err), 2) << bad;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("--debris-cell"), std::string::npos) << err;
  }
}

// Width and height from a PNG file's IHDR chunk (0 x 0 when it is not a PNG).
std::pair<int, int> PngSize(const std::string& path) {
  const std::string bytes = ReadText(path);
  if (bytes.size() < 24 || bytes.compare(1, 3, "PNG") != 0) return {0, 0};
  const auto be32 = [&](std::size_t at) {
    int v = 0;
    for (std::size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(bytes[at + k]);
    return v;
  };
  return {be32(16), be32(20)};
}

// With the renderer, --plots writes debris_map.png: the 24 x 12 cells of 0.5 m on a plot area
// of 640 x 320 pixels, plus the margins (render::HeatMapSpec). Without it, one line, exit 2.
TEST(DebrisField, PlotsWriteTheDebrisMap) {
  const ScopedDir dir;
  const DebrisScene scene;
  const std::string path = dir.File("debris.h5"), plots = dir.File("plots");
  scene.Write(path);
  std::string err;
  const int code = RunAnalyze(dir, "'" + path + "' --plots '" + plots + "'", &err);
  if (code == 0) {
    EXPECT_EQ(PngSize(plots + "/debris_map.png"), (std::pair<int, int>{640 + 260, 320 + 120}));
    return;
  }
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("--plots"), std::string::npos) << err;
}

}  // namespace
}  // namespace rubble::analysis
