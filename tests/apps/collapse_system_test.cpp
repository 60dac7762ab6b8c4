// System test (issue 14): a small RC frame loses a column, with contacts, through the real
// `rubble run` and `rubble analyze` binaries, and the books close: the fragments and the
// standing structure hold all the mass, the energy budget closes, DR is in [0, 1] and agrees
// with the failures, and 1 and 2 threads give the same results.
//
// The scene is examples/frame-column-removal-contacts.toml (the paper's scenario: plastic law
// and failure rule, dynamic equilibration under the service load, collisions and the ground)
// made small through `--set`: 2 x 2 x 2 cells, 3 elements per member (143 nodes, 222 elements),
// alpha = 0.6, the corner column of the upper storey removed. It collapses partly: the corner
// bay of the top floor falls onto the floor below (a hammer), DR = 0.625, 31 elements failed
// when written (2026-12-16). One run takes ~1 s of CPU (10,101 Verlet steps to t = 2.5 s).
//
// Threads: the state is the same bit for bit for any thread count (the force sums are
// deterministic: docs/ARCHITECTURE.md), but the energy accounts of the elements (plastic
// work, damping) are per-thread partial sums added in thread order, so they agree to
// round-off only (kThreadEnergyTol).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// Masses are sums of a few hundred positive doubles, so round-off only.
constexpr double kMassTol = 1e-9;  // relative to the total mass
// The energy budget of the run (analysis energy: max over frames of |closure error| over the
// energy moved). The explicit integration with contacts, plasticity and failures closes it to
// well under 1 % on this frame (see the measured value printed by the test).
constexpr double kEnergyClosureTol = 0.01;
// 1 vs 2 threads: energy series differences, relative to the energy moved (measured 5e-16).
constexpr double kThreadEnergyTol = 1e-12;

using rubble::test::ReadText;

// The small frame's overrides (each a `--set KEY=VALUE`).
const std::vector<std::string> kOverrides = {
    "frame.cells=[2,2,2]",
    "frame.n_column=3",
    "frame.n_beam=3",
    "frame.alpha=0.6",
    "frame.beta=0.2",
    "protocol.remove=[[0,0,2]]",
    "protocol.relax_t_max=0.3",
    "simulation.t_end=2.5",
    "simulation.output_interval=0.02",
    // The scene was chosen (partial collapse) with the rotational inertia x 4; the example's
    // "auto" gives 1 on this coarse mesh, and with it the frame collapses totally.
    "simulation.inertia_scale=4",
    // ... and with phi^th read "exact" (2 eps_u,s L^e / h^e: 2.8 rad for this mesh's long slab
    // elements); with the table's 0.1 rad for every element its slabs break and it falls whole.
    "plasticity.rotation_threshold=\"exact\"",
};

class CollapseSystem : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rubble_collapse_system_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  // Runs `rubble ARGS`, stdout and stderr to LOG; returns the exit status.
  int Rubble(const std::string& args, const std::string& log) const {
    const std::string cmd =
        "'" + std::string(RUBBLE_BINARY) + "' " + args + " >'" + (dir_ / log).string() + "' 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // `rubble run` of the small frame with `threads` threads, then `rubble analyze` of its run
  // file: the analysis report (JSON), the fragments (CSV) and the run summary (JSON).
  struct Result {
    Json summary, report;
    std::vector<double> fragment_masses;
    fs::path run_file;
  };
  Result RunAndAnalyze(int threads) const {
    Result r;
    const std::string tag = "t" + std::to_string(threads);
    r.run_file = dir_ / (tag + ".h5");
    std::string args = "run '" + std::string(RUBBLE_SOURCE_DIR) +
                       "/examples/frame-column-removal-contacts.toml' -q -o '" +
                       r.run_file.string() + "' --threads " + std::to_string(threads) +
                       " --summary-json '" + (dir_ / (tag + ".summary.json")).string() + "'";
    for (const std::string& o : kOverrides) args += " --set '" + o + "'";
    EXPECT_EQ(Rubble(args, tag + ".run.log"), 0) << ReadText(dir_ / (tag + ".run.log"));
    r.summary = Json::parse(ReadText(dir_ / (tag + ".summary.json")));
    const fs::path json = dir_ / (tag + ".report.json"), csv = dir_ / (tag + ".fragments.csv");
    EXPECT_EQ(Rubble("analyze '" + r.run_file.string() + "' --json '" + json.string() +
                         "' --csv '" + csv.string() + "'",
                     tag + ".analyze.log"),
              0)
        << ReadText(dir_ / (tag + ".analyze.log"));
    r.report = Json::parse(ReadText(json));
    // fragments.csv: fragment,component,nodes,mass,...
    std::istringstream lines(ReadText(csv));
    std::string line;
    std::getline(lines, line);
    EXPECT_EQ(line.rfind("fragment,component,nodes,mass,", 0), 0u) << line;
    while (std::getline(lines, line)) {
      std::stringstream cells(line);
      std::string cell;
      for (int k = 0; k < 4; ++k) std::getline(cells, cell, ',');
      r.fragment_masses.push_back(std::stod(cell));
    }
    return r;
  }
  fs::path dir_;
};

TEST_F(CollapseSystem, SmallFrameLosingAColumnKeepsItsBooks) {
  const std::string binary = RUBBLE_BINARY;
  if (!fs::exists(binary)) GTEST_SKIP() << "no rubble binary at " << binary;
  const Result one = RunAndAnalyze(1);
  ASSERT_FALSE(HasFailure());

  // The run: the protocol went through, and the removal was followed by a collapse.
  const Json& s = one.summary;
  EXPECT_EQ(s.at("status"), "completed");
  EXPECT_EQ(s.at("exit_code"), 0);
  const std::optional<EndPhase> end = ParseEndPhase(s.at("end_phase").get<std::string>());
  ASSERT_TRUE(end.has_value()) << s.at("end_phase");
  EXPECT_TRUE(*end == EndPhase::kRest || *end == EndPhase::kTEnd) << s.at("end_phase");
  const std::optional<ServiceStatus> service =
      ParseServiceStatus(s.at("service_status").get<std::string>());
  ASSERT_TRUE(service.has_value()) << s.at("service_status");
  EXPECT_EQ(CarriesServiceLoad(*service), true) << s.at("service_status");
  EXPECT_TRUE(s.at("removal_time").is_number());
  const Json& r = one.report;
  EXPECT_EQ(r.at("run").at("end_phase"), s.at("end_phase"));
  EXPECT_EQ(r.at("run").at("service_status"), s.at("service_status"));

  // Mass: every node not excluded (the removed column's own nodes) is in a fragment or in the
  // standing structure, and nothing else; at frame 0 nothing is excluded.
  const Json& f = r.at("fragments");
  const double total = f.at("total_mass").get<double>();
  const double in_fragments =
      std::accumulate(one.fragment_masses.begin(), one.fragment_masses.end(), 0.0);
  ASSERT_EQ(one.fragment_masses.size(), f.at("count").get<std::size_t>());
  EXPECT_GT(f.at("count").get<int>(), 0);
  EXPECT_NEAR(in_fragments + f.at("standing_mass").get<double>(), total, kMassTol * total);
  EXPECT_NEAR(f.at("fragment_mass").get<double>(), in_fragments, kMassTol * total);
  const RunReader reader(one.run_file.string());
  const std::vector<double>& mass = reader.Static().mass;
  const double all = std::accumulate(mass.begin(), mass.end(), 0.0);
  const double heaviest = *std::max_element(mass.begin(), mass.end());
  const int excluded = f.at("excluded_nodes").get<int>();
  EXPECT_LE(total, all * (1 + kMassTol));
  EXPECT_LE(all - total, excluded * heaviest * (1 + kMassTol) + kMassTol * all);
  EXPECT_LE(excluded, 2);  // the interior nodes of the one removed column (3 elements)

  // Energy: the budget closes.
  const double closure = r.at("energy").at("max_relative_closure_error").get<double>();
  std::printf("[ info     ] energy closure error max %.3g %% of the energy moved\n", 100 * closure);
  EXPECT_LT(closure, kEnergyClosureTol);

  // DR in [0, 1], and consistent with the failures: no loss without failed elements, and the
  // collapse class follows DR.
  const Json& d = r.at("demolition");
  ASSERT_TRUE(d.at("available").get<bool>());
  const double dr = d.at("dr").get<double>();
  EXPECT_GE(dr, 0.0);
  EXPECT_LE(dr, 1.0);
  const Json& failures = r.at("failures");
  if (dr > 0) {
    EXPECT_GT(failures.at("failed").get<int>(), 0);
    EXPECT_GT(failures.at("failed_after_removal").get<int>(), 0);
  }
  // The scene was chosen to collapse partly; another outcome is a change of the model's.
  EXPECT_GT(dr, 0.0) << "the scene no longer collapses";
  EXPECT_LT(dr, 1.0) << "the scene now collapses totally";
  EXPECT_GT(f.at("standing_mass").get<double>(), 0.0);
  const std::optional<CollapseClass> cls =
      ParseCollapseClass(r.at("classification").at("collapse").get<std::string>());
  ASSERT_TRUE(cls.has_value());
  EXPECT_EQ(*cls, dr >= 1 ? CollapseClass::kTotal
                          : (dr > 0 ? CollapseClass::kPartial : CollapseClass::kNone));
  EXPECT_EQ(failures.at("removed").get<int>(), 3);  // the column's 3 elements
  EXPECT_EQ(failures.at("failed").get<int>(), s.at("failed_elements").get<int>());

  // 2 threads: the same run (see the top of the file), so the same report but for the file's
  // name and the energies' round-off.
  const Result two = RunAndAnalyze(2);
  ASSERT_FALSE(HasFailure());
  Json a = one.report, b = two.report;
  a["run"].erase("path");
  b["run"].erase("path");
  const Json ea = a.at("energy"), eb = b.at("energy");
  a.erase("energy");
  b.erase("energy");
  EXPECT_EQ(a, b) << "1 vs 2 threads differ";
  const double scale = ea.at("scale").get<double>();
  ASSERT_EQ(ea.size(), eb.size());
  for (const auto& [key, series] : ea.items()) {
    const Json& other = eb.at(key);
    if (!series.is_array()) {  // scale, max_closure_error, the relative errors
      const bool relative = key.find("relative") != std::string::npos;
      EXPECT_NEAR(series.get<double>(), other.get<double>(),
                  kThreadEnergyTol * (relative ? 1.0 : scale))
          << key;
      continue;
    }
    ASSERT_EQ(series.size(), other.size()) << key;
    for (std::size_t k = 0; k < series.size(); ++k) {
      EXPECT_NEAR(series[k].get<double>(), other[k].get<double>(), kThreadEnergyTol * scale)
          << key << "[" << k << "]";
    }
  }
  EXPECT_EQ(one.fragment_masses, two.fragment_masses);
  for (const char* key : {"end_phase", "service_status", "removal_time", "failed_elements", "steps",
                          "frames", "time", "peak_kinetic_energy"}) {
    EXPECT_EQ(one.summary.at(key), two.summary.at(key)) << key;
  }
}

}  // namespace
}  // namespace rubble
