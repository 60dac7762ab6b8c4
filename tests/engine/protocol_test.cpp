// The simulation protocol on a small generated frame: equilibrate (statically, or by dynamic
// relaxation), remove a column, run on.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

constexpr double kBudgetTol = 5e-3;  // energy budget error / gravitational work released

Scene SmallFrame(double alpha, double beta, EquilibriumMethod method = EquilibriumMethod::kStatic) {
  Scene sc;
  sc.source_path = "<protocol>";
  FrameParams fp;
  fp.cells_x = 2;
  fp.cells_y = 1;
  fp.storeys = 1;
  fp.alpha = alpha;
  fp.beta = beta;
  fp.n_column = 3;
  fp.n_beam = 4;
  GenerateFrame(fp, sc);
  sc.simulation.t_end = 1.5;
  sc.simulation.output_interval = 0.05;
  sc.plasticity.enabled = true;
  sc.plasticity.beta = beta;
  sc.protocol.enabled = true;
  sc.protocol.equilibrium = method;
  sc.protocol.relax_damping = 40;
  sc.protocol.remove = {ColumnRef{1, 0, 1}};
  return sc;
}

class ProtocolByMethod : public ::testing::TestWithParam<EquilibriumMethod> {};

INSTANTIATE_TEST_SUITE_P(Methods, ProtocolByMethod,
                         ::testing::Values(EquilibriumMethod::kStatic, EquilibriumMethod::kDynamic),
                         [](const auto& p) { return std::string(ToString(p.param)); });

TEST_P(ProtocolByMethod, EquilibratesRemovesTheColumnAndRunsOn) {
  const Scene sc = SmallFrame(1.0, 0.2, GetParam());
  Simulation sim(sc, 1);
  const double e0 = sim.model().ComputeEnergies().Total();
  const double g0 = sim.model().ComputeEnergies().gravitational;
  RunControl control;
  control.t_end = sc.simulation.t_end;
  control.output_interval = sc.simulation.output_interval;
  const RunResult r = RunSimulation(sim, nullptr, control);
  EXPECT_EQ(r.exit_code, 0) << r.status;
  EXPECT_TRUE(r.equilibrium_converged);
  EXPECT_EQ(r.service_status, ServiceStatus::kIntact);
  if (GetParam() == EquilibriumMethod::kStatic) {
    EXPECT_EQ(r.equilibrium_time, 0.0);  // solved at the start
    ASSERT_TRUE(r.static_equilibrium.has_value());
    EXPECT_TRUE(r.static_equilibrium->converged);
  } else {
    EXPECT_GT(r.equilibrium_time, 0.0);
    EXPECT_FALSE(r.static_equilibrium.has_value());
  }
  EXPECT_NEAR(r.removal_time, r.equilibrium_time, 1e-12);
  EXPECT_TRUE(r.end_phase == EndPhase::kRest || r.end_phase == EndPhase::kTEnd)
      << ToString(r.end_phase);
  const std::vector<int> removed = ColumnElements(sc, 1, 0, 1);
  ASSERT_EQ(removed.size(), 3u);
  for (int e : removed) {
    EXPECT_FALSE(sim.model().IsIntact(e));
    EXPECT_EQ(sim.model().failure_cause()[e], static_cast<std::int8_t>(FailureCause::kRemoved));
    EXPECT_NEAR(sim.model().failure_time()[e], r.removal_time, 1e-12);
  }
  const Energies e = sim.model().ComputeEnergies();
  const double released = (g0 - e.gravitational) - e.external;  // work of gravity and loads
  ASSERT_GT(released, 0.0);
  EXPECT_LT(std::abs(e.Total() - e0), kBudgetTol * released)
      << "damping " << e.damping << " plastic " << e.plastic << " removed " << e.removed;
}

// Far too slender (alpha = 0.1): the columns' Euler load (~0.5 kN) is far below their share of
// the weight (~15 kN). Dynamic relaxation sees elements fail as it sags; the static solve
// finds no equilibrium at any load step above its smallest: it says so and stops, or (the
// default) hands over to dynamic relaxation.
TEST_P(ProtocolByMethod, ServiceFailureStopsTheRun) {
  Scene sc = SmallFrame(0.1, 0.0, GetParam());
  Simulation sim(sc, 1);
  RunControl control;
  control.t_end = 1.0;
  control.output_interval = 0.05;
  const RunResult r = RunSimulation(sim, nullptr, control);
  EXPECT_TRUE(std::isnan(r.removal_time));
  // The static solve hands over to dynamic relaxation (static_fallback), which sees the
  // elements fail.
  EXPECT_EQ(r.end_phase, EndPhase::kServiceFailure);
  EXPECT_EQ(r.service_status, ServiceStatus::kFailed);
  EXPECT_GT(r.failed_elements, 0u);
  if (GetParam() == EquilibriumMethod::kStatic) {
    sc.protocol.static_fallback = false;
    Simulation stopped(sc, 1);
    const RunResult s = RunSimulation(stopped, nullptr, control);
    EXPECT_EQ(s.end_phase, EndPhase::kNoEquilibrium);
    EXPECT_EQ(s.service_status, ServiceStatus::kNotConverged);
    EXPECT_EQ(s.exit_code, 1);
  }
}

// The runs that decide a boundary (`rubble sweep --boundary`) stop once decided.
TEST_P(ProtocolByMethod, StopAtEquilibriumEndsBeforeTheRemoval) {
  Scene sc = SmallFrame(1.0, 0.2, GetParam());
  sc.protocol.stop_at_equilibrium = true;
  Simulation sim(sc, 1);
  RunControl control;
  control.t_end = sc.simulation.t_end;
  control.output_interval = sc.simulation.output_interval;
  const RunResult r = RunSimulation(sim, nullptr, control);
  EXPECT_EQ(r.exit_code, 0) << r.status;
  EXPECT_EQ(r.end_phase, EndPhase::kEquilibrium);
  EXPECT_EQ(r.service_status, ServiceStatus::kIntact);
  EXPECT_TRUE(std::isnan(r.removal_time));
  EXPECT_NEAR(r.time, r.equilibrium_time, 0.01);
  for (int e : ColumnElements(sc, 1, 0, 1)) EXPECT_TRUE(sim.model().IsIntact(e));
}

// The paper's mesh (h/L ~ 1) at alpha = 1.2, beta = 0: the removal breaks the beams over it.
Scene BrittlePaperMeshFrame() {
  Scene sc = SmallFrame(1.2, 0.0, EquilibriumMethod::kDynamic);
  FrameParams fp = *sc.frame;
  fp.n_column = fp.n_beam = 0;
  Scene fresh;
  fresh.source_path = sc.source_path;
  GenerateFrame(fp, fresh);
  fresh.simulation = sc.simulation;
  fresh.plasticity = sc.plasticity;
  fresh.protocol = sc.protocol;
  fresh.protocol.relax_t_max = 0.05;
  return fresh;
}

TEST(Protocol, StopAtFailureEndsAtTheFirstFailureAfterTheRemoval) {
  auto scene = [](bool stop) {
    Scene sc = BrittlePaperMeshFrame();
    sc.simulation.t_end = 0.6;
    sc.protocol.stop_at_failure = stop;
    return sc;
  };
  RunControl control;
  control.t_end = 0.6;
  control.output_interval = 0.05;
  const Scene all = scene(false);
  Simulation full(all, 1);
  const RunResult f = RunSimulation(full, nullptr, control);
  ASSERT_GT(f.failed_elements, 1u) << f.status;
  const Scene first = scene(true);
  Simulation stopped(first, 1);
  const RunResult s = RunSimulation(stopped, nullptr, control);
  EXPECT_EQ(s.exit_code, 0) << s.status;
  EXPECT_EQ(s.end_phase, EndPhase::kFailure);
  EXPECT_GE(s.failed_elements, 1u);
  EXPECT_LT(s.failed_elements, f.failed_elements);
  // It ended where the first failure happened (failures are checked between step batches).
  double first_failure = INFINITY;
  for (const FailureEvent& e : stopped.model().failures()) {
    if (e.cause != FailureCause::kRemoved) first_failure = std::min(first_failure, e.time);
  }
  EXPECT_GE(s.time, first_failure);
  EXPECT_LT(s.time - first_failure, 0.01);
}

// protocol.quiet_duration: a frame that holds and vibrates on (the rest threshold out of reach)
// ends "quiet" long before t_end, with the failures of the same run continued to t_end.
TEST(Protocol, QuietEndsAHoldingFrameWithTheFailuresOfTheFullRun) {
  Scene sc = SmallFrame(1.0, 0.2);
  sc.protocol.rest_kinetic_energy = 1e-12;  // never at rest
  sc.contact.enabled = true;  // the removed column's spheres land on the ground, not fall on
  RunControl control;
  control.t_end = 3.0;
  control.output_interval = 0.05;
  Simulation full(sc, 1);
  const RunResult f = RunSimulation(full, nullptr, control);
  ASSERT_EQ(f.exit_code, 0) << f.status;
  ASSERT_EQ(f.end_phase, EndPhase::kTEnd);
  sc.protocol.quiet_duration = 0.3;
  Simulation quiet(sc, 1);
  const RunResult q = RunSimulation(quiet, nullptr, control);
  ASSERT_EQ(q.exit_code, 0) << q.status;
  EXPECT_EQ(q.end_phase, EndPhase::kQuiet);
  EXPECT_GE(q.time, q.removal_time + 0.3);
  EXPECT_LT(q.time, 0.5 * control.t_end);
  EXPECT_EQ(q.failed_elements, f.failed_elements);
  EXPECT_EQ(quiet.model().NumPlasticised(), full.model().NumPlasticised());
  // No failure and no yield in the run's last quiet_duration, and none after it in the full run.
  for (const FailureEvent& e : full.model().failures())
    EXPECT_LT(e.time, q.time - 0.3) << "a failure after the quiet end";
}

// The quiet rule never ends a run before a failure to come: at beta = 0 (no yielding) the
// structure accelerates into the gap after the removal (its kinetic energy grows, its worst
// failure index climbs), and the beams over the removed column break later than
// quiet_duration after the removal.
TEST(Protocol, QuietDoesNotEndARunBeforeALateFailure) {
  auto scene = [](double quiet) {
    Scene sc = BrittlePaperMeshFrame();
    sc.protocol.quiet_duration = quiet;
    return sc;
  };
  RunControl control;
  control.t_end = 0.8;
  control.output_interval = 0.05;
  const Scene all = scene(0);
  Simulation full(all, 1);
  const RunResult f = RunSimulation(full, nullptr, control);
  ASSERT_GT(f.failed_elements, 1u) << f.status;
  double first_failure = INFINITY;
  for (const FailureEvent& e : full.model().failures()) {
    if (e.cause != FailureCause::kRemoved) first_failure = std::min(first_failure, e.time);
  }
  const double delay = first_failure - f.removal_time;
  ASSERT_GT(delay, 0.02);
  const Scene with_quiet = scene(0.5 * delay);
  Simulation q(with_quiet, 1);
  const RunResult r = RunSimulation(q, nullptr, control);
  EXPECT_EQ(r.exit_code, 0) << r.status;
  EXPECT_GT(r.time, first_failure);
  EXPECT_EQ(r.failed_elements, f.failed_elements);
}

// A run killed after the removal (SIGKILL: no destructor, no end-of-run attributes) still
// tells how the intact structure carried its service load and when the column went: the
// protocol's attributes are written when they become known.
TEST(Protocol, KilledRunKeepsTheProtocolAttributes) {
  const Scene sc = SmallFrame(1.0, 0.2);
  RunControl control;
  control.t_end = sc.simulation.t_end;
  control.output_interval = sc.simulation.output_interval;
  double removal_time = 0;
  {
    Simulation sim(sc, 1);
    const RunResult r = RunSimulation(sim, nullptr, control);
    ASSERT_EQ(r.exit_code, 0) << r.status;
    ASSERT_EQ(r.service_status, ServiceStatus::kIntact);
    ASSERT_LT(r.removal_time + 0.2, control.t_end);
    removal_time = r.removal_time;
  }
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("rubble_killed_protocol_" + std::to_string(::getpid()) + ".h5"))
                               .string();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // the child runs until 0.2 s after the removal, then dies uncleanly
    try {
      Simulation sim(sc, 1);
      RunStatic run;
      sim.FillRunStatic(run);
      RunWriter writer(path, run);
      RunControl c = control;
      c.progress_interval_s = 0;  // a callback after every batch of steps
      c.progress = [&](const RunProgress& p) {
        if (p.time > removal_time + 0.2) ::raise(SIGKILL);
      };
      RunSimulation(sim, &writer, c);
    } catch (...) {
    }
    ::_exit(3);  // not reached when the kill came
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the child ended by itself";
  {
    RunReader reader(path);
    EXPECT_EQ(reader.Status(), RunStatus::kRunning);
    EXPECT_EQ(reader.StringAttribute("phase").value_or(""), "collapse");
    EXPECT_EQ(reader.StringAttribute("service_status").value_or(""), "intact");
    EXPECT_EQ(reader.NumberAttribute("equilibrium_converged").value_or(-1), 1.0);
    EXPECT_NEAR(reader.NumberAttribute("equilibrium_time").value_or(-1), removal_time, 1e-12);
    EXPECT_NEAR(reader.NumberAttribute("removal_time").value_or(-1), removal_time, 1e-12);
    EXPECT_FALSE(reader.StringAttribute("end_phase").has_value());  // only at the end
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace rubble
