// WorkSplit (work_split.hpp): contiguous ranges of a loop's chunks at about equal measured
// time, and the element loop that uses it, whose results do not depend on the split.
#include "rubble/engine/work_split.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "rubble/engine/beam_batch.hpp"
#include "rubble/engine/integrator.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/scene_io.hpp"

namespace rubble {
namespace {

std::vector<std::int64_t> Ranges(const WorkSplit& w, int team) {
  std::vector<std::int64_t> b;
  for (int t = 0; t <= team; ++t) b.push_back(w.begin(t));
  return b;
}

TEST(WorkSplit, ByCountUntilEveryChunkIsMeasured) {
  WorkSplit w;
  w.Reserve(10, 2);
  w.Split(10, 2);
  EXPECT_EQ(Ranges(w, 2), (std::vector<std::int64_t>{0, 5, 10}));
  for (int c = 0; c < 9; ++c) w.Record(c, c == 0 ? 1000 : 1);  // chunk 9 never ran
  w.Split(10, 3);
  EXPECT_EQ(Ranges(w, 3), (std::vector<std::int64_t>{0, 3, 6, 10}));
  w.Split(12, 2);  // more chunks than measured
  EXPECT_EQ(Ranges(w, 2), (std::vector<std::int64_t>{0, 6, 12}));
}

TEST(WorkSplit, BoundariesWhereTheMeasuredTimeIsShared) {
  WorkSplit w;
  w.Reserve(8, 4);
  const std::uint64_t cost[8] = {1, 1, 1, 1, 1, 1, 3, 7};  // 16 in all
  for (int c = 0; c < 8; ++c) w.Record(c, cost[c]);
  w.Split(8, 2);
  EXPECT_EQ(Ranges(w, 2), (std::vector<std::int64_t>{0, 7, 8}));  // 9 : 7 (8 : 8 splits chunk 6)
  w.Split(8, 4);  // shares of 4: chunk 6 goes to the second (9 against 8, within half of it)
  EXPECT_EQ(Ranges(w, 4), (std::vector<std::int64_t>{0, 4, 7, 7, 8}));
  w.Split(8, 1);
  EXPECT_EQ(Ranges(w, 1), (std::vector<std::int64_t>{0, 8}));
  // A team larger than reserved, and a thread beyond the split's team, which gets nothing.
  w.Split(8, 6);
  EXPECT_EQ(w.begin(6), 8);
  EXPECT_EQ(w.begin(9), 8);
  EXPECT_EQ(w.team(), 6);
}

TEST(WorkSplit, CostsAreRunningMeansOfTheTimes) {
  WorkSplit w;
  w.Reserve(2, 2);
  w.Record(0, 100);
  w.Record(1, 100);
  for (int k = 0; k < 50; ++k) w.Record(1, 300);  // chunk 1 became 3x as dear
  w.Split(2, 2);
  EXPECT_EQ(Ranges(w, 2), (std::vector<std::int64_t>{0, 1, 2}));
  WorkSplit v;
  v.Reserve(4, 2);
  for (int c = 0; c < 4; ++c) v.Record(c, 100);
  v.Record(3, 1000);  // one slow evaluation moves a running mean by a tenth of the change
  v.Split(4, 2);
  EXPECT_EQ(Ranges(v, 2), (std::vector<std::int64_t>{0, 2, 4}));
}

// The element loop of the paper's frame (2 x 2 x 2 cells, plastic with failure), its nodes
// displaced and rotated at random so that some elements yield, some fail and the others stay
// elastic: the loads, the dissipated power, the plastic history and the failures of one
// evaluation are those of one thread, bit for bit, whatever split of the chunks the threads
// run (the measured costs set so that one thread gets a single chunk, or all but one).
TEST(ElementSplit, AnySplitGivesTheLoadsOfOneThreadBitForBit) {
  // "exact": its beams and columns (L^e / h^e = 0.98 here) fail at 2 % smaller rotations than
  // with the table's 0.1 rad, which this perturbation needs to make some fail.
  const Scene scene = LoadScene(RUBBLE_SOURCE_DIR "/examples/frame-column-removal.toml",
                                {"frame.cells=[2,2,2]", "frame.alpha=0.6", "frame.beta=0.2",
                                 "plasticity.rotation_threshold=\"exact\""});
  auto perturbed = [&](int threads) {
    auto m = std::make_unique<Model>(scene);
    m->SetThreads(threads);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-1, 1);
    NodeState& s = m->nodes();
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double amp = i % 3 == 0 ? 0.02 : 1e-4;  // a third of the nodes far past yield
      s.q[i] = QuatFromRotationVector(amp * Vec3(u(rng), u(rng), u(rng))) * s.q[i];
      s.x[i] += 1e-3 * amp * Vec3(u(rng), u(rng), u(rng));
      s.v[i] = Vec3(u(rng), u(rng), u(rng));
      s.w[i] = Vec3(u(rng), u(rng), u(rng));
    }
    return m;
  };
  const auto ref = perturbed(1);
  NodeLoads want;
  want.Resize(ref->NumNodes());
  const double want_power = ref->ComputeForces(want);
  const std::int64_t chunks = ref->element_split().reserved();
  ASSERT_GE(chunks, 3) << ref->NumElements() << " elements";
  ASSERT_GT(ref->failures().size(), 0u);
  ASSERT_LT(ref->failures().size(), ref->NumElements() / 2);
  ASSERT_GT(ref->NumPlasticised(), 0u);
  std::vector<double> want_damage, want_plastic;
  ref->FillDamage(want_damage, want_plastic);

  struct Case {
    int threads;
    std::int64_t dear;  // the chunk whose cost dwarfs the others'
    std::int64_t boundary;
  };
  for (const Case& c : {Case{2, 0, 1}, Case{2, chunks - 1, chunks - 1}, Case{3, 1, 1}}) {
    const auto m = perturbed(c.threads);
    for (std::int64_t k = 0; k < chunks; ++k) m->element_split().Record(k, k == c.dear ? 1e15 : 1);
    NodeLoads got;
    got.Resize(m->NumNodes());
    const double power = m->ComputeForces(got);
    const std::string what =
        std::to_string(c.threads) + " threads, dear chunk " + std::to_string(c.dear);
    EXPECT_EQ(m->element_split().begin(1), c.boundary) << what;
    EXPECT_EQ(power, want_power) << what;
    for (std::size_t i = 0; i < m->NumNodes(); ++i) {
      ASSERT_EQ(got.f[i], want.f[i]) << what << ", node " << i;
      ASSERT_EQ(got.t[i], want.t[i]) << what << ", node " << i;
    }
    ASSERT_EQ(m->failures().size(), ref->failures().size()) << what;
    for (std::size_t k = 0; k < m->failures().size(); ++k) {
      EXPECT_EQ(m->failures()[k].element, ref->failures()[k].element) << what;
    }
    std::vector<double> damage, plastic;
    m->FillDamage(damage, plastic);
    EXPECT_EQ(damage, want_damage) << what;
    EXPECT_EQ(plastic, want_plastic) << what;
    EXPECT_EQ(m->ComputeEnergies().plastic, ref->ComputeEnergies().plastic) << what;
  }
}

// The same perturbed frame stepped by velocity Verlet at each element-kernel width this CPU
// has (2, and 4 with AVX): positions, rotations, plastic history, failures and every energy
// account are the same bit for bit. The chunks of the loop's sums are of elements, not
// batches, so the plastic work and damping power are summed in the same groups at any width.
TEST(ElementSplit, EveryKernelWidthGivesTheSameStepsAndEnergiesBitForBit) {
  const Scene scene = LoadScene(RUBBLE_SOURCE_DIR "/examples/frame-column-removal.toml",
                                {"frame.cells=[2,2,2]", "frame.alpha=0.6", "frame.beta=0.2",
                                 "simulation.integrator=\"verlet\""});
  EXPECT_THROW(Model(scene).SetBeamBatchWidth(3), std::invalid_argument);  // on every CPU
  std::vector<int> widths;
  for (int width : {2, 4}) {
    if (BeamBatchKernelOfWidth(width).loads != nullptr) widths.push_back(width);
  }
  if (widths.size() < 2) GTEST_SKIP() << "one element-kernel width on this build or CPU";
  struct Run {
    NodeState s;
    Energies e;
    std::size_t failures = 0, plasticised = 0;
  };
  auto run = [&](int width) {
    Model m(scene);
    m.SetThreads(1);
    m.SetBeamBatchWidth(width);
    EXPECT_EQ(m.beam_batch_width(), width);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    NodeState& s = m.nodes();
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double amp = i % 3 == 0 ? 0.01 : 1e-4;
      s.q[i] = QuatFromRotationVector(amp * Vec3(u(rng), u(rng), u(rng))) * s.q[i];
      s.v[i] = Vec3(u(rng), u(rng), u(rng));
      s.w[i] = 10.0 * Vec3(u(rng), u(rng), u(rng));
    }
    auto integrator = MakeIntegrator(IntegratorKind::kVerlet);
    integrator->Initialize(m, 1.0 / m.EstimateStability().omega_max);
    for (int step = 0; step < 100; ++step) integrator->Step(m);
    return Run{m.nodes(), m.ComputeEnergies(), m.failures().size(), m.NumPlasticised()};
  };
  const Run ref = run(widths[0]);
  EXPECT_GT(ref.plasticised, 0u);
  EXPECT_GT(ref.e.plastic, 0.0);
  for (std::size_t k = 1; k < widths.size(); ++k) {
    const Run got = run(widths[k]);
    const std::string what = "width " + std::to_string(widths[k]);
    for (std::size_t i = 0; i < ref.s.size(); ++i) {
      ASSERT_EQ(got.s.x[i], ref.s.x[i]) << what << ", node " << i;
      ASSERT_EQ(got.s.q[i].coeffs(), ref.s.q[i].coeffs()) << what << ", node " << i;
    }
    EXPECT_EQ(got.failures, ref.failures) << what;
    EXPECT_EQ(got.plasticised, ref.plasticised) << what;
    EXPECT_EQ(got.e.plastic, ref.e.plastic) << what;
    EXPECT_EQ(got.e.damping, ref.e.damping) << what;
    EXPECT_EQ(got.e.kinetic, ref.e.kinetic) << what;
    EXPECT_EQ(got.e.elastic, ref.e.elastic) << what;
  }
}

}  // namespace
}  // namespace rubble
