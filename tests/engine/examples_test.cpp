// Every shipped example parses, builds a simulation (model, stability estimate, protocol
// columns resolved) and says what its header promises. An example that drifts from the scene
// format or the engine fails here, not in a user's hands.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

std::vector<std::string> ExampleScenes() {
  std::vector<std::string> paths;
  for (const auto& entry : std::filesystem::directory_iterator(RUBBLE_SOURCE_DIR "/examples")) {
    // sweep-*.toml and study-*.toml are `rubble sweep` / `rubble study` files, not scenes
    // (tests/apps checks them).
    const std::string name = entry.path().filename().string();
    if (name.starts_with("sweep-") || name.starts_with("study-")) continue;
    if (entry.path().extension() == ".toml") paths.push_back(entry.path().string());
  }
  std::sort(paths.begin(), paths.end());
  return paths;
}

TEST(Examples, EveryExampleBuildsASimulation) {
  const std::vector<std::string> paths = ExampleScenes();
  ASSERT_GE(paths.size(), 5u);  // cantilever, frame, two column removals, sphere pile
  for (const std::string& path : paths) {
    SCOPED_TRACE(path);
    Scene scene;
    ASSERT_NO_THROW(scene = LoadScene(path));
    std::unique_ptr<Simulation> sim;
    ASSERT_NO_THROW(sim = std::make_unique<Simulation>(scene, 1));
    EXPECT_GT(sim->dt(), 0.0);
    EXPECT_LT(sim->dt(), scene.simulation.output_interval);
    EXPECT_GT(scene.simulation.t_end, 0.0);
    EXPECT_TRUE(sim->StateIsSane(1e3, nullptr));
  }
}

// The paper's scenario (Sec. "Simulating Progressive Collapse"): alpha = 0.6, beta = 0.2,
// equilibrated, the central column of the y = 0 facade removed at the ground storey, run to
// rest. With and without contacts the structure and protocol are the same.
void ExpectPaperScenario(const std::string& name, bool contacts) {
  SCOPED_TRACE(name);
  const Scene s = LoadScene(std::string(RUBBLE_SOURCE_DIR "/examples/") + name);
  ASSERT_TRUE(s.frame.has_value());
  EXPECT_EQ(s.frame->alpha, 0.6);
  EXPECT_EQ(s.frame->beta, 0.2);
  EXPECT_EQ(s.nodes.size(), 20669u);
  EXPECT_EQ(s.elements.size(), 39236u);
  EXPECT_TRUE(s.plasticity.enabled);
  EXPECT_TRUE(s.plasticity.failure);
  EXPECT_EQ(s.plasticity.beta, 0.2);
  EXPECT_EQ(s.plasticity.psi, 1.0);
  EXPECT_TRUE(s.protocol.enabled);
  EXPECT_TRUE(s.protocol.equilibrate);
  EXPECT_EQ(s.protocol.equilibrium, EquilibriumMethod::kDynamic);  // static: docs/model.md
  EXPECT_TRUE(s.protocol.stop_at_rest);
  ASSERT_EQ(s.protocol.remove.size(), 1u);
  EXPECT_EQ(s.protocol.remove[0].i, s.frame->cells_x / 2);
  EXPECT_EQ(s.protocol.remove[0].j, 0);
  EXPECT_EQ(s.protocol.remove[0].storey, 1);
  // The speed levers the ensembles support (docs/ACCURACY.md): Verlet at 1.6 / omega_max
  // with the rotational inertia scaled as far as the rotational modes bound dt ("auto").
  EXPECT_EQ(s.simulation.integrator, IntegratorKind::kVerlet);
  EXPECT_EQ(s.simulation.dt_safety, 1.6);
  EXPECT_TRUE(s.simulation.inertia_scale_auto);
  if (contacts) {
    EXPECT_EQ(s.protocol.rest_relative, 0.02);  // docs/PERFORMANCE.md, "A run that ends"
  }
  EXPECT_EQ(s.simulation.global_damping, 0.0);
  EXPECT_EQ(s.contact.enabled, contacts);
  const Simulation sim(s, 1);
  // The removed column segment: its elements are columns of the ground storey at x = 2 L, y = 0.
  ASSERT_FALSE(sim.removal_elements().empty());
  const double L = s.frame->L, H = s.frame->H;
  for (int e : sim.removal_elements()) {
    const ElementRecord& el = s.elements[static_cast<std::size_t>(e)];
    EXPECT_EQ(el.kind, MemberKind::kColumn);
    EXPECT_EQ(el.storey, 1);
    for (int n : {el.n0, el.n1}) {
      const Vec3& x = s.nodes[static_cast<std::size_t>(n)].x;
      EXPECT_NEAR(x.x(), 2 * L, 1e-9);
      EXPECT_NEAR(x.y(), 0.0, 1e-9);
      EXPECT_GE(x.z(), -1e-9);
      EXPECT_LE(x.z(), H + 1e-9);
    }
  }
}

TEST(Examples, ColumnRemovalExamplesAreThePapersScenario) {
  ExpectPaperScenario("frame-column-removal.toml", false);
  ExpectPaperScenario("frame-column-removal-contacts.toml", true);
}

// The demo of scripts/setup.sh (examples/demo-collapse.toml): a small frame with contacts whose
// intact structure carries its service load and whose column removal breaks further elements.
// Run here up to the first failure after the removal (protocol.stop_at_failure), about 0.2 s of
// simulated time on 713 nodes (a second or two); the whole collapse to rest is what setup runs.
TEST(Examples, DemoCollapseEquilibratesAndTheRemovalBreaksElements) {
  Scene s = LoadScene(RUBBLE_SOURCE_DIR "/examples/demo-collapse.toml");
  ASSERT_TRUE(s.frame.has_value());
  EXPECT_EQ(s.frame->cells_x, 2);
  EXPECT_EQ(s.frame->cells_y, 2);
  EXPECT_EQ(s.frame->storeys, 2);
  EXPECT_TRUE(s.contact.enabled);
  EXPECT_TRUE(s.plasticity.failure);
  EXPECT_TRUE(s.protocol.enabled);
  EXPECT_TRUE(s.protocol.stop_at_rest);
  EXPECT_EQ(s.nodes.size(), 713u);
  s.protocol.stop_at_failure = true;
  Simulation sim(s, 1);
  RunControl control;
  control.t_end = s.simulation.t_end;
  control.output_interval = s.simulation.output_interval;
  const RunResult r = RunSimulation(sim, nullptr, control);
  EXPECT_EQ(r.exit_code, 0) << r.status;
  EXPECT_TRUE(r.equilibrium_converged);
  EXPECT_EQ(r.service_status, ServiceStatus::kIntact);
  EXPECT_GT(r.removal_time, 0.0);
  EXPECT_EQ(r.end_phase, EndPhase::kFailure);
  EXPECT_GE(r.failed_elements, 1u);
  EXPECT_LT(r.time, r.removal_time + 0.5);
}

}  // namespace
}  // namespace rubble
