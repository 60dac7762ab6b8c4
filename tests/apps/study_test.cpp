// `rubble study accuracy` on a small study: the CSV's rows and columns, closed-form errors,
// an unstable choice, the default and the Pareto front, ensemble errors, and bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/test_files.hpp"

namespace {

namespace fs = std::filesystem;

using rubble::test::ReadText;

// CSV rows as maps by header name (the study writes no commas inside cells but in `choice`).
std::vector<std::map<std::string, std::string>> ReadCsv(const fs::path& path) {
  std::istringstream in(ReadText(path));
  std::string line;
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char c : line) {
      if (c == '"') {
        quoted = !quoted;
      } else if (c == ',' && !quoted) {
        cells.push_back(cell);
        cell.clear();
      } else {
        cell += c;
      }
    }
    cells.push_back(cell);
    if (header.empty()) {
      header = cells;
      continue;
    }
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
    rows.push_back(row);
  }
  return rows;
}

class Study : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("rubble_study_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  int Run(const std::string& args, std::string* err) {
    const fs::path e = dir_ / "stderr.txt";
    const std::string cmd = std::string("'") + RUBBLE_BINARY + "' study accuracy " + args + " 2>'" +
                            e.string() + "' >/dev/null";
    const int status = std::system(cmd.c_str());
    *err = ReadText(e);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // `rubble study accuracy FILE -o DIR/out EXTRA`.
  int RunOn(const fs::path& file, const std::string& extra, std::string* err) {
    return RunTo(file, dir_ / "out", extra, err);
  }
  // `rubble study accuracy FILE -o OUT EXTRA` (built by appending: GCC 12 warns, wrongly, of an
  // overlapping memcpy in "'" + std::string&&).
  int RunTo(const fs::path& file, const fs::path& out, const std::string& extra, std::string* err) {
    std::string args = "'";
    args += file.string();
    args += "' -o '";
    args += out.string();
    args += "'";
    args += extra;
    return Run(args, err);
  }
  fs::path dir_;
};

// The portal problem's small frame, its ensemble and its reference method (several tests).
const std::string kSmallPortal =
    "[problem.set]\n\"frame.cells\" = [2, 1, 1]\n\"frame.alpha\" = 1.2\n"
    "\"frame.beta\" = 0.0\n\"protocol.remove\" = [[1, 0, 1]]\n"
    "\"protocol.relax_t_max\" = 0.05\n\"protocol.perturbation\" = 1e-4\n"
    "\"simulation.t_end\" = 0.3\n"
    "[problem.reference]\n\"simulation.integrator\" = \"gear5\"\n"
    "\"simulation.dt_safety\" = 0.25\n\"simulation.inertia_scale\" = 1\n";

// The head of a [[problem]] on a shipped example scene.
std::string ProblemHead(const std::string& name, const std::string& example) {
  return "[[problem]]\nname = \"" + name + "\"\nbase = \"" + RUBBLE_SOURCE_DIR + "/examples/" +
         example + "\"\n";
}

TEST_F(Study, ClosedFormAndEnsembleErrorsWithDefaultAndParetoFront) {
  const fs::path file = dir_ / "study.toml";
  std::ofstream(file) << ProblemHead("cantilever", "cantilever.toml")
                      << "default = { \"simulation.integrator\" = \"gear5\", "
                         "\"simulation.dt_safety\" = 0.25 }\n"
                         "[problem.choices]\n\"simulation.integrator\" = [\"gear5\", \"verlet\"]\n"
                         "\"simulation.dt_safety\" = [0.25, 1.9]\n"
                         "[[problem.measure]]\nname = \"tip\"\nnode = 8\ncomponent = \"z\"\n"
                         "exact = -0.0105351\n"
                      << ProblemHead("portal", "frame-column-removal.toml") << "seeds = [1, 2]\n"
                      << kSmallPortal
                      << "[problem.choices]\n\"simulation.dt_safety\" = [1.6]\n"
                         "[[problem.measure]]\nname = \"failed\"\ncolumn = \"failed\"\n";
  std::string err;
  ASSERT_EQ(RunOn(file, " --jobs 2", &err), 0) << err;
  const auto rows = ReadCsv(dir_ / "out" / "accuracy.csv");
  ASSERT_EQ(rows.size(), 5u);  // 4 cantilever choices, 1 portal choice
  for (const char* col : {"problem", "measure", "integrator", "dt", "dt_fraction", "inertia_scale",
                          "elements_per_member", "contacts", "output_interval", "error", "spread",
                          "wall_s", "cpu_s", "steps", "is_default"}) {
    EXPECT_TRUE(rows[0].count(col)) << col;
  }
  for (const auto& r : rows) {  // the run's own CPU seconds: positive, finite
    const double cpu = std::stod(r.at("cpu_s"));
    EXPECT_TRUE(cpu > 0.0 && std::isfinite(cpu)) << r.at("cpu_s");
  }
  int defaults = 0, unstable = 0, front = 0;
  for (const auto& r : rows) {
    if (r.at("problem") != "cantilever") continue;
    // Gear-6 at omega dt = 1.9 is past its stability limit (~0.6): no answer at any cost.
    if (r.at("integrator") == "gear5" && r.at("dt_fraction") == "1.9") {
      ++unstable;
      EXPECT_EQ(r.at("error"), "inf");
      continue;
    }
    // Every stable choice settles onto the closed form (exact at the nodes) within 1e-4.
    EXPECT_LT(std::stod(r.at("error")), 1e-4) << r.at("choice");
    if (r.at("is_default") == "true") {
      ++defaults;
      EXPECT_EQ(r.at("integrator"), "gear5");
      EXPECT_EQ(r.at("dt_fraction"), "0.25");
    }
    front += r.at("pareto") == "true";
  }
  EXPECT_EQ(unstable, 1);
  EXPECT_EQ(defaults, 1);
  EXPECT_GE(front, 1);
  // The ensemble measure: error in units of the reference spread, the spread given.
  const auto& p = rows.back();
  EXPECT_EQ(p.at("problem"), "portal");
  EXPECT_FALSE(p.at("spread").empty());
  EXPECT_GE(std::stod(p.at("error")), 0.0);
  EXPECT_TRUE(fs::exists(dir_ / "out" / "portal" / "reference" / "table.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "out" / "summary.txt"));
}

// With `choice_seeds`, every choice is an ensemble (one run per seed, protocol.seed a grid
// axis of the choices' sweep): its row's value, CPU time and steps are the members' means, and
// `runs` counts them; an "auto" inertia scale is reported with the factor it chose.
TEST_F(Study, ChoiceEnsembleIsTheMembersMean) {
  const fs::path file = dir_ / "study.toml";
  std::ofstream(file) << ProblemHead("portal", "frame-column-removal.toml")
                      << "seeds = [1, 2]\nchoice_seeds = [3, 4]\n"
                         "default = { \"simulation.inertia_scale\" = \"auto\" }\n"
                      << kSmallPortal
                      << "[problem.choices]\n\"simulation.inertia_scale\" = [1, \"auto\"]\n"
                         "[[problem.measure]]\nname = \"failed\"\ncolumn = \"failed\"\n";
  std::string err;
  ASSERT_EQ(RunOn(file, " --jobs 2", &err), 0) << err;
  const auto rows = ReadCsv(dir_ / "out" / "accuracy.csv");
  ASSERT_EQ(rows.size(), 2u);  // two choices, one measure
  const auto members = ReadCsv(dir_ / "out" / "portal" / "choices" / "table.csv");
  ASSERT_EQ(members.size(), 4u);  // 2 choices x 2 seeds
  for (const auto& r : rows) {
    SCOPED_TRACE(r.at("choice"));
    EXPECT_EQ(r.at("runs"), "2");
    const bool automatic = r.at("inertia_scale").rfind("auto:", 0) == 0;
    EXPECT_EQ(r.at("is_default"), automatic ? "true" : "false");
    double failed = 0, cpu = 0, applied = 0;
    int n = 0;
    for (const auto& m : members) {
      if ((m.at("simulation.inertia_scale") == "auto") != automatic) continue;
      ++n;
      failed += std::stod(m.at("failed"));
      cpu += std::stod(m.at("cpu_s"));
      applied = std::stod(m.at("inertia_scale"));
    }
    ASSERT_EQ(n, 2);
    EXPECT_NEAR(std::stod(r.at("value")), failed / n, 1e-4 * std::max(1.0, failed / n));
    EXPECT_NEAR(std::stod(r.at("cpu_s")), cpu / n, 1e-3 * cpu / n);
    if (automatic) {
      // This mesh (h/L ~ 1) is bound by its rotational modes at x 1: "auto" scales, below the cap.
      EXPECT_GT(applied, 1.5);
      EXPECT_LT(applied, 10.0);
      EXPECT_NEAR(std::stod(r.at("inertia_scale").substr(5)), applied, 0.01 * applied);
    } else {
      EXPECT_EQ(applied, 1.0);
    }
  }
  // A bad choice_seeds is the usual one-line error.
  std::ofstream(file) << ProblemHead("portal", "frame-column-removal.toml")
                      << "seeds = [1, 2]\nchoice_seeds = \"many\"\n"
                         "[problem.choices]\n\"simulation.dt_safety\" = [1.6]\n"
                         "[[problem.measure]]\nname = \"failed\"\ncolumn = \"failed\"\n";
  EXPECT_EQ(RunTo(file, dir_ / "bad", "", &err), 2);
  EXPECT_NE(err.find("choice_seeds"), std::string::npos) << err;
  EXPECT_NE(err.find("many"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

TEST_F(Study, ExampleStudyFileIsValidInFullAndQuick) {
  std::string err;
  const std::string ex = std::string(RUBBLE_SOURCE_DIR) + "/examples/study-accuracy.toml";
  for (const char* quick : {"", " --quick"}) {
    EXPECT_EQ(Run("'" + ex + "' -o '" + (dir_ / "x").string() + "' --dry-run" + quick, &err), 0)
        << err;
  }
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

TEST_F(Study, BadStudyFileIsOneLineAndExit2) {
  const fs::path file = dir_ / "bad.toml";
  std::ofstream(file) << ProblemHead("x", "cantilever.toml")
                      << "[problem.choices]\n"
                         "\"simulation.dt_safty\" = [0.5]\n"
                         "[[problem.measure]]\nname = \"tip\"\nnode = 8\nexact = 1.0\n";
  std::string err;
  EXPECT_EQ(RunOn(file, "", &err), 2);
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("dt_safty"), std::string::npos) << err;
}

// Final-state measures of the head-on pair (examples/head-on-pair.toml): a node's velocity
// and the total momentum, read from the last frame of each run file.
TEST_F(Study, FinalVelocityAndMomentumMeasures) {
  const fs::path file = dir_ / "pair.toml";
  std::ofstream(file) << ProblemHead("pair", "head-on-pair.toml")
                      << "contacts = true\n"
                         "[problem.choices]\n\"simulation.integrator\" = [\"gear5\", \"verlet\"]\n"
                         "\"simulation.dt_safety\" = [0.05]\n"
                         "[[problem.measure]]\nname = \"rebound\"\nnode = 0\ncomponent = \"x\"\n"
                         "quantity = \"velocity\"\nexact = -0.5\n"
                         "[[problem.measure]]\nname = \"momentum\"\nquantity = \"momentum\"\n"
                         "component = \"x\"\nexact = 0.0\n"
                         "[[problem.measure]]\nname = \"moved\"\nnode = 1\ncomponent = \"x\"\n"
                         "quantity = \"displacement\"\nexact = 0.05\n";
  std::string err;
  ASSERT_EQ(RunOn(file, " --jobs 2", &err), 0) << err;
  const auto rows = ReadCsv(dir_ / "out" / "accuracy.csv");
  ASSERT_EQ(rows.size(), 6u);  // 2 choices x 3 measures
  for (const auto& r : rows) {
    SCOPED_TRACE(r.at("measure") + " " + r.at("choice"));
    const double value = std::stod(r.at("value")), error = std::stod(r.at("error"));
    if (r.at("measure") == "rebound") {
      // Sphere 0 came in at +0.5 m/s and leaves at -0.5 m/s (elastic, equal masses).
      EXPECT_NEAR(value, -0.5, 5e-3);
      EXPECT_LT(error, 1e-2);
    } else if (r.at("measure") == "momentum") {
      EXPECT_LT(std::abs(value), 1e-9);  // kg m/s, against 5.24 per sphere
    } else {
      // Sphere 1 at -0.5 m/s for 0.1 s, then back at +0.5 m/s after the contact (~30 ms):
      // it ends 0.05 m - 0.5 m/s x the contact time beyond its start.
      EXPECT_GT(value, 0.0);
      EXPECT_LT(value, 0.05);
      EXPECT_NEAR(error, std::abs(value - 0.05) / 0.05, 1e-4);
    }
  }
}

TEST_F(Study, BadMeasureQuantityIsOneLineAndExit2) {
  const std::string head = ProblemHead("x", "head-on-pair.toml") +
                           "[problem.choices]\n"
                           "\"simulation.dt_safety\" = [0.5]\n[[problem.measure]]\nname = \"v\"\n";
  // (measure body, words the message must name)
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"node = 0\nquantity = \"speed\"\nexact = 1.0\n", {"quantity", "speed"}},
      {"node = 0\nquantity = 3\nexact = 1.0\n", {"quantity", "'3'"}},
      {"quantity = \"velocity\"\nexact = 1.0\n", {"node", "velocity"}},
      {"node = 1\nquantity = \"momentum\"\nexact = 0.0\n", {"node", "momentum"}},
      {"column = \"energy_closure\"\nquantity = \"velocity\"\nexact = 0.0\n",
       {"quantity", "column"}},
  };
  for (const auto& [body, names] : cases) {
    SCOPED_TRACE(body);
    const fs::path file = dir_ / "bad.toml";
    std::ofstream(file) << head << body;
    std::string err;
    EXPECT_EQ(RunOn(file, "", &err), 2);
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find(file.string()), std::string::npos) << err;
    for (const std::string& n : names) EXPECT_NE(err.find(n), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir_ / "out"));
  }
}

}  // namespace
