// The physics as a library of its own: this executable links rubble::physics alone (with its
// rubble::records), no scene file, run file or run loop, so neither toml++, HDF5 nor libdeflate
// (tests/CMakeLists.txt; physics_needs_no_file_formats checks the libraries' NEEDED entries).
// A cantilever built from records in code, stepped with the physics' own integrators.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>

#include "engine/test_scenes.hpp"
#include "rubble/engine/integrator.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/run_records.hpp"

namespace rubble {
namespace {

// Relative, a damped run to rest against the closed form (as tests/engine/dynamics_test.cpp,
// which runs the same cantilever through the Simulation).
constexpr double kStaticTol = 1e-3;
// Undamped, relative to the peak kinetic energy: velocity Verlet measured 4.5e-4 at the
// derived dt on this cantilever (docs/PERFORMANCE.md), so 1e-3 bounds it.
constexpr double kVerletDriftBound = 1e-3;

constexpr double kLength = 4.0, kSide = 0.3;
constexpr int kElements = 4;

double EI() { return 30e9 * std::pow(kSide, 4) / 12.0; }

// The model, its integrator and the step count: the Simulation's loop (engine/run) reduced to
// what the physics needs.
struct Stepper {
  Model model;
  std::unique_ptr<Integrator> integrator;
  double dt = 0;
  std::int64_t steps = 0;

  explicit Stepper(const Scene& scene)
      : model(scene), integrator(MakeIntegrator(scene.simulation.integrator)) {
    model.SetThreads(1);
    dt = integrator->DefaultSafety() / model.EstimateStability().omega_max;
    integrator->Initialize(model, dt);
  }
  void Advance(std::int64_t n) {
    for (std::int64_t k = 0; k < n; ++k) {
      model.set_time(static_cast<double>(steps + 1) * dt);
      integrator->Step(model);
      ++steps;
    }
  }
};

TEST(PhysicsOnly, CantileverTipDeflectionMatchesClosedForm) {
  Scene sc = test::LineScene(kElements, kLength, kSide);
  const double P = 1000.0;  // [N], w/L ~ 3e-4: linear regime
  sc.loads.push_back(LoadRecord{kElements, Vec3(0, 0, -P), Vec3::Zero()});
  sc.simulation.global_damping = 100.0;  // ~ critical for the first mode
  Stepper s(sc);
  ASSERT_GT(s.dt, 0.0);
  s.Advance(static_cast<std::int64_t>(0.6 / s.dt));
  const NodeState& n = s.model.nodes();
  const double w = -n.x[kElements].z();
  const double w_exact = P * std::pow(kLength, 3) / (3 * EI());
  const double rot = RotationVectorFromQuat(n.q[kElements]).y();
  const double rot_exact = P * kLength * kLength / (2 * EI());
  EXPECT_NEAR(w / w_exact, 1.0, kStaticTol) << "w = " << w << " exact " << w_exact;
  EXPECT_NEAR(rot / rot_exact, 1.0, kStaticTol) << "rot = " << rot << " exact " << rot_exact;
}

TEST(PhysicsOnly, UndampedCantileverConservesEnergy) {
  Scene sc = test::LineScene(kElements, kLength, kSide);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  sc.simulation.gravity = Vec3(0, 0, -9.81);
  sc.nodes[kElements].v = Vec3(0, 0.5, 0.5);
  Stepper s(sc);
  const double e0 = s.model.ComputeEnergies().Total();
  double drift = 0, ke_max = 0;
  const std::int64_t steps = static_cast<std::int64_t>(0.6 / s.dt);
  for (std::int64_t k = 0; k < steps; k += 20) {
    s.Advance(20);
    const Energies e = s.model.ComputeEnergies();
    drift = std::max(drift, std::abs(e.Total() - e0));
    ke_max = std::max(ke_max, e.kinetic);
  }
  ASSERT_GT(ke_max, 0.0);
  EXPECT_LT(drift / ke_max, kVerletDriftBound);
}

// The checkpoint records (run_records.hpp) without a run file: a state saved, restored into a
// model built afresh from the same scene, goes on bit for bit as the original.
TEST(PhysicsOnly, CheckpointInMemoryContinuesBitForBit) {
  Scene sc = test::LineScene(kElements, kLength, kSide);
  sc.nodes[kElements].v = Vec3(0.1, 0.4, -0.3);
  Stepper a(sc);
  a.Advance(500);
  Checkpoint cp;
  a.model.SaveState(cp);
  a.integrator->SaveState(cp);
  Stepper b(sc);
  b.model.RestoreState(cp);
  b.integrator->RestoreState(cp, b.model.NumNodes());
  b.steps = a.steps;
  a.Advance(500);
  b.Advance(500);
  for (std::size_t i = 0; i < a.model.NumNodes(); ++i) {
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(a.model.nodes().x[i][d], b.model.nodes().x[i][d]) << "node " << i;
      EXPECT_EQ(a.model.nodes().v[i][d], b.model.nodes().v[i][d]) << "node " << i;
    }
  }
}

}  // namespace
}  // namespace rubble
