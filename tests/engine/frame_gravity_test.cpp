// System tests on the paper's frame and on the examples, through the library and the CLI.
// Robust quantities only: displacements bounds, symmetry, energy budget.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "common/test_files.hpp"
#include "rubble/engine/frame.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

// Elastic 4x4x4 frame at alpha = 0.6 under gravity, G_d and Q, switched on at t = 0.
// Interior columns carry ~350 kN at the base (EA = 9.7e8 N): static roof shortening ~2.7 mm,
// reached within the run (axial periods are ~ms). On top of that a floor can sag at most
// g t^2 / 2 = 2 mm in 0.02 s, as if in free fall.
constexpr double kMaxColumnShortening = 4e-3;  // [m] at the roof joints: 1.5 x static
constexpr double kMaxDisplacement = 6e-3;      // [m]: column shortening + free-fall sag
constexpr double kSymmetryTol = 1e-9;          // [m] mean horizontal displacement
constexpr double kBudgetTol = 1e-3;            // energy budget error / gravitational work

TEST(FrameUnderGravity, ElasticFrameAtAlpha06Stands) {
  Scene sc;
  sc.source_path = "<test>";
  FrameParams fp;
  fp.alpha = 0.6;
  GenerateFrame(fp, sc);
  sc.simulation.global_damping = 5.0;
  Simulation sim(sc, 2);
  const std::vector<Vec3> x0 = sim.model().nodes().x;
  const double e0 = sim.model().ComputeEnergies().Total();
  const double g0 = sim.model().ComputeEnergies().gravitational;
  sim.Advance(std::llround(0.02 / sim.dt()));
  std::string why;
  ASSERT_TRUE(sim.StateIsSane(100.0, &why)) << why;
  const NodeState& s = sim.model().nodes();
  double max_disp = 0, max_roof_shortening = 0;
  Vec3 mean = Vec3::Zero();
  const double roof = fp.storeys * fp.H;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 d = s.x[i] - x0[i];
    max_disp = std::max(max_disp, d.norm());
    mean += d;
    if (sc.nodes[i].kind == MemberKind::kColumn && std::abs(x0[i].z() - roof) < 1e-9)
      max_roof_shortening = std::max(max_roof_shortening, -d.z());
  }
  mean /= static_cast<double>(s.size());
  EXPECT_LT(max_disp, kMaxDisplacement);
  EXPECT_GT(max_disp, 1e-5);  // it does respond to gravity
  EXPECT_LT(max_roof_shortening, kMaxColumnShortening);
  EXPECT_LT(std::abs(mean.x()), kSymmetryTol);
  EXPECT_LT(std::abs(mean.y()), kSymmetryTol);
  const Energies e = sim.model().ComputeEnergies();
  const double work = g0 - e.gravitational + (-e.external);  // released by gravity and loads
  EXPECT_GT(work, 0);
  EXPECT_LT(std::abs(e.Total() - e0), kBudgetTol * work)
      << "kinetic " << e.kinetic << " elastic " << e.elastic << " damping " << e.damping;
}

// The cantilever example through the CLI: the run file's last frame matches P L^3 / (3 E I).
TEST(Examples, CantileverRunMatchesClosedForm) {
  const std::string src = RUBBLE_SOURCE_DIR;
  const test::ScopedDir scoped;
  const std::filesystem::path& dir = scoped.path;
  const std::string out = (dir / "cantilever.h5").string();
  const std::string cmd = std::string(RUBBLE_BINARY) + " run " + src +
                          "/examples/cantilever.toml -o " + out + " -q --threads 1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const Scene sc = LoadScene(src + "/examples/cantilever.toml");
  ASSERT_EQ(sc.loads.size(), 1u);
  const double P = -sc.loads[0].force.z();
  const Material& m = sc.materials[0];
  const Section& sec = sc.sections[0];
  const double L = sc.nodes.back().x.x();
  const double w_exact = P * L * L * L / (3 * m.E * sec.Iy);
  RunReader reader(out);
  ASSERT_GE(reader.NumFrames(), 2);
  Frame f;
  reader.ReadFrame(reader.NumFrames() - 1, f);
  const double w = -f.position[sc.loads[0].node].z();
  EXPECT_NEAR(w / w_exact, 1.0, 2e-3);
  EXPECT_EQ(reader.Status(), RunStatus::kCompleted);
}

// Bad input gives exit code 2 and one line naming the file.
TEST(Examples, BadSceneExitsWithCode2) {
  const test::ScopedDir scoped;
  const std::filesystem::path& dir = scoped.path;
  const std::string scene = (dir / "bad.toml").string();
  {
    FILE* f = std::fopen(scene.c_str(), "w");
    std::fputs("[simulation]\nt_end = 1.0\n[frame]\nalpha = -1.0\n", f);
    std::fclose(f);
  }
  const std::string err = (dir / "bad.err").string();
  const std::string cmd = std::string(RUBBLE_BINARY) + " run " + scene + " -o " +
                          (dir / "bad.h5").string() + " 2> " + err;
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  std::FILE* f = std::fopen(err.c_str(), "r");
  ASSERT_NE(f, nullptr);
  char line[1024] = {};
  ASSERT_NE(std::fgets(line, sizeof line, f), nullptr);
  std::fclose(f);
  const std::string msg = line;
  EXPECT_NE(msg.find("bad.toml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("alpha"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-1"), std::string::npos) << msg;
}

}  // namespace
}  // namespace rubble
