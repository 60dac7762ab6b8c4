// Sleeping spheres ([contact] sleep_velocity, docs/contacts.md, "Sleeping spheres"): a sphere at
// rest falls asleep and stays exactly where it is, debris wakes it and it moves, a settled
// pile comes to the awake pile's rest state, the energy budget closes with the kinetic
// energy taken, bonded nodes never sleep, a checkpoint resumes bit for bit (the scene keys:
// contact_test.cpp, ContactScene.SleepKeysAreValidated).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "rubble/engine/contact.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

constexpr double kR = 0.1, kMass = 10.0, kG = 9.81;
constexpr double kSleepVelocity = 1e-3;  // [m/s]
constexpr double kSleepTime = 0.05;      // [s]
constexpr double kBudgetTol = 1e-4;      // energy budget drift / gravitational energy released
// [m] a pile with most spheres asleep against the same pile awake, 4 s after the drop: 2 % of
// a radius (measured 8.1e-4 m: the awake pile still creeps at up to 1.2 mm/s, which the spheres
// asleep below 1 mm/s do not follow).
constexpr double kPileTol = 2e-3;
constexpr double kMoved = 1e-3;  // [m] "the woken sphere moved": 1 % of a radius

Scene Loose(const std::vector<Vec3>& x, bool sleeping) {
  Scene sc;
  sc.source_path = "<test>";
  sc.simulation.gravity = Vec3(0, 0, -kG);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  sc.simulation.t_end = 10;
  for (std::size_t i = 0; i < x.size(); ++i) {
    NodeRecord r;
    r.id = static_cast<std::int64_t>(i);
    r.x = x[i];
    r.radius = kR;
    r.mass = kMass;
    sc.nodes.push_back(r);
  }
  sc.contact.enabled = true;
  sc.contact.friction = FrictionLaw::kSpring;  // piles come to rest sphere by sphere
  if (sleeping) {
    sc.contact.sleep_velocity = kSleepVelocity;
    sc.contact.sleep_time = kSleepTime;
  }
  return sc;
}

void AdvanceTo(Simulation& sim, double t) {
  const auto steps = static_cast<std::int64_t>(std::ceil((t - sim.time()) / sim.dt()));
  if (steps > 0) sim.Advance(steps);
}

std::uint8_t State(const Simulation& sim, int i) {
  return sim.model().contacts().sleep_state()[static_cast<std::size_t>(i)];
}

TEST(Sleeping, SphereAtRestSleepsInPlaceAndFallingDebrisWakesIt) {
  // A on the ground; B falls from 1.5 m and hits it off-centre at ~0.48 s.
  Scene sc = Loose({Vec3(0, 0, kR), Vec3(0.06, 0, 1.5)}, true);
  Simulation sim(sc, 1);
  const Energies e0 = sim.model().ComputeEnergies();
  AdvanceTo(sim, 0.3);
  ASSERT_EQ(State(sim, 0), ContactModel::kAsleep);
  EXPECT_EQ(State(sim, 1), ContactModel::kAwake);  // falling
  const NodeState& s = sim.model().nodes();
  EXPECT_EQ(s.v[0], Vec3::Zero());
  const Vec3 x_sleep = s.x[0];
  AdvanceTo(sim, 0.4);
  EXPECT_EQ(s.x[0], x_sleep);  // frozen exactly while asleep
  EXPECT_EQ(sim.model().contacts().asleep(), 1);
  bool woke = false;
  double moved = 0.0;
  while (sim.time() < 1.2) {
    sim.Advance(20);
    woke = woke || State(sim, 0) != ContactModel::kAsleep;
    moved = std::max(moved, (s.x[0] - x_sleep).norm());
  }
  EXPECT_TRUE(woke);
  EXPECT_GT(moved, kMoved);
  // The budget closes: the kinetic energy of the spheres put to sleep is booked as contact
  // dissipation.
  const Energies e = sim.model().ComputeEnergies();
  EXPECT_LT(std::abs(e.Total() - e0.Total()) / std::abs(e0.gravitational - e.gravitational),
            kBudgetTol);
}

// A square pyramid of 14 spheres dropped a few mm onto a 3 x 3 base (base pitch 2 r + 2 mm,
// each sphere shifted by up to 1 mm, seeded): it settles in a fraction of a second.
std::vector<Vec3> PileStart() {
  std::vector<Vec3> x;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-1e-3, 1e-3);
  const double p = 2 * kR + 2e-3, h = std::sqrt(4 * kR * kR - 0.5 * p * p) + 5e-3;
  for (int layer = 0; layer < 3; ++layer) {
    const int m = 3 - layer;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j)
        x.emplace_back(p * (i + 0.5 * layer) + jitter(rng), p * (j + 0.5 * layer) + jitter(rng),
                       kR + layer * h);
  }
  return x;
}

// The pile's scene: normal damping near critical (the paper's gamma_n, 50 x critical on a
// 10 kg sphere, lets a heap sink into itself for seconds; docs/PERFORMANCE.md).
Scene PileScene(bool sleeping) {
  Scene sc = Loose(PileStart(), sleeping);
  sc.contact.sphere_sphere.gamma_n = 1e3;
  sc.contact.sphere_ground.gamma_n = 2e3;
  return sc;
}

TEST(Sleeping, SettlingPileFallsAsleepNearWhereTheAwakePileCreeps) {
  Simulation awake(PileScene(false), 1), sleeping(PileScene(true), 1);
  const Energies e0 = sleeping.model().ComputeEnergies();
  AdvanceTo(awake, 4.0);
  AdvanceTo(sleeping, 4.0);
  const NodeState &a = awake.model().nodes(), &b = sleeping.model().nodes();
  EXPECT_GE(sleeping.model().contacts().asleep(), 7);  // measured 10 of 14
  double worst = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, (a.x[i] - b.x[i]).norm());
  EXPECT_LT(worst, kPileTol);
  const Energies e = sleeping.model().ComputeEnergies();
  EXPECT_LT(std::abs(e.Total() - e0.Total()) / std::abs(e0.gravitational - e.gravitational),
            kBudgetTol);
}

TEST(Sleeping, BondedNodesSleepOnlyOnceTheirLastElementFails) {
  // Two nodes joined by one element, lying on the ground; a loose sphere beside them.
  Scene sc = test::LineScene(1, 0.3, 0.05, Vec3::UnitX(), kR, Support::kFree);
  for (NodeRecord& r : sc.nodes) r.x.z() = kR;
  NodeRecord loose;
  loose.id = 99;
  loose.x = Vec3(0, 1.0, kR);
  loose.radius = kR;
  loose.mass = kMass;
  sc.nodes.push_back(loose);
  sc.simulation.gravity = Vec3(0, 0, -kG);
  sc.simulation.integrator = IntegratorKind::kVerlet;
  sc.simulation.t_end = 10;
  sc.contact.enabled = true;
  sc.contact.friction = FrictionLaw::kSpring;
  sc.contact.sleep_velocity = kSleepVelocity;
  sc.contact.sleep_time = kSleepTime;
  Simulation sim(sc, 1);
  AdvanceTo(sim, 0.3);
  EXPECT_EQ(State(sim, 2), ContactModel::kAsleep);
  EXPECT_EQ(State(sim, 0), ContactModel::kAwake);
  EXPECT_EQ(State(sim, 1), ContactModel::kAwake);
  sim.model().RemoveElement(0, sim.time());
  // A run resumed after the failure: its freed nodes may sleep as well.
  Checkpoint cp;
  sim.SaveState(cp);
  Simulation resumed(sc, 1);
  resumed.RestoreState(cp);
  AdvanceTo(sim, 0.6);
  AdvanceTo(resumed, 0.6);
  EXPECT_EQ(State(sim, 0), ContactModel::kAsleep);
  EXPECT_EQ(State(sim, 1), ContactModel::kAsleep);
  EXPECT_EQ(resumed.model().contacts().sleep_state(), sim.model().contacts().sleep_state());
  EXPECT_EQ(resumed.model().nodes().x, sim.model().nodes().x);
}

TEST(Sleeping, CheckpointResumesBitForBit) {
  // The scene of the first test, saved with one sphere asleep and one falling, resumed
  // through the impact that wakes the first.
  const Scene sc = Loose({Vec3(0, 0, kR), Vec3(0.06, 0, 1.5)}, true);
  Simulation first(sc, 1);
  AdvanceTo(first, 0.3);
  ASSERT_EQ(first.model().contacts().asleep(), 1);
  Checkpoint cp;
  first.SaveState(cp);
  const auto steps = static_cast<std::int64_t>(0.5 / first.dt());
  first.Advance(steps);
  EXPECT_EQ(State(first, 0), ContactModel::kAwake);  // woken on the way
  Simulation second(sc, 1);
  second.RestoreState(cp);
  EXPECT_EQ(second.model().contacts().sleep_state(), std::vector<std::uint8_t>({1, 0}));
  EXPECT_EQ(second.model().nodes().inv_mass[0], 0.0);
  second.Advance(steps);
  const NodeState &a = first.model().nodes(), &b = second.model().nodes();
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.x[i], b.x[i]) << i;
    EXPECT_EQ(a.v[i], b.v[i]) << i;
    EXPECT_EQ(a.inv_mass[i], b.inv_mass[i]) << i;
  }
  EXPECT_EQ(first.model().contacts().sleep_state(), second.model().contacts().sleep_state());
  EXPECT_EQ(first.model().ComputeEnergies().Total(), second.model().ComputeEnergies().Total());
}

}  // namespace
}  // namespace rubble
