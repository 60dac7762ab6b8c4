// The two sequenced demolitions of examples/ ([[protocol.sequence]], issue 39), through the
// real `rubble run` and `rubble analyze`, on a coarse mesh of their frame (5 elements a member,
// 2,189 nodes, ~10 s each): the interior-first sequence brings the frame down inside its
// footprint, the side cut throws debris beyond the cut facade. Measured by the debris field of
// the last frame (docs/analysis.md, "Debris field").
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "common/test_process.hpp"

namespace rubble {
namespace {

using Json = nlohmann::json;

// The share of the total mass farther than `margin` [m] outside the footprint (the report's
// exclusion-zone masses).
double MassBeyond(const Json& debris, double margin) {
  for (const Json& b : debris["mass_beyond"]) {
    if (b["margin_m"].get<double>() == margin) return b["fraction_of_total"].get<double>();
  }
  ADD_FAILURE() << "no margin " << margin;
  return NAN;
}

// Runs the example on the coarse mesh and returns its report's debris object.
Json Demolish(const test::ScopedDir& dir, const std::string& name) {
  const std::string run = dir.File(name + ".h5"), report = dir.File(name + ".json");
  const test::ChildExit r = test::RunRubble(
      {"run", std::string(RUBBLE_SOURCE_DIR "/examples/") + name + ".toml", "-q", "-o", run,
       "--threads", "1", "--set", "frame.n_column=5", "--set", "frame.n_beam=5"},
      dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  const test::ChildExit a = test::RunRubble({"analyze", run, "--json", report}, dir.path);
  EXPECT_EQ(a.code, 0) << a.err;
  const Json j = Json::parse(test::ReadText(report));
  EXPECT_EQ(j["run"]["end_phase"], "rest") << name;
  return j["debris"];
}

TEST(Demolition, InteriorFirstStaysInsideItsFootprint) {
  const test::ScopedDir dir;
  const Json d = Demolish(dir, "demolition-interior-first");
  const double share = d["mass_kg"].get<double>() / d["total_mass_kg"].get<double>();
  std::printf("interior first: debris %.2f of the mass, %.4f beyond 0.5 m, farthest %.2f m\n",
              share, MassBeyond(d, 0.5), d["max_distance_outside_m"].get<double>());
  EXPECT_GT(share, 0.9);                                      // the frame came down
  EXPECT_LT(MassBeyond(d, 0.5), 0.02);                        // measured 0.0068
  EXPECT_LT(d["max_distance_outside_m"].get<double>(), 1.5);  // measured 0.74 m
}

TEST(Demolition, SideCutThrowsDebrisBeyondTheCutFacade) {
  const test::ScopedDir dir;
  const Json d = Demolish(dir, "demolition-side-cut");
  std::printf("side cut: %.4f beyond 2 m, farthest %.2f m\n", MassBeyond(d, 2.0),
              d["max_distance_outside_m"].get<double>());
  EXPECT_GT(MassBeyond(d, 2.0), 0.03);                        // measured 0.069
  EXPECT_GT(d["max_distance_outside_m"].get<double>(), 4.0);  // measured 6.38 m
  // Beyond the cut y = 0 facade, not the others: the grid's first row lies below y = -2 m.
  EXPECT_LT(d["grid"]["origin_y_m"].get<double>(), -2.0);
  EXPECT_GT(d["grid"]["origin_x_m"].get<double>(), -3.0);
}

}  // namespace
}  // namespace rubble
