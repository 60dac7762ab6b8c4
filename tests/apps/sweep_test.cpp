// `rubble sweep`: grid tables, resume, refusals, MPI farming and boundary bisection, run as a
// user runs them (the rubble binary), on a small frame (2 x 1 x 1 cells, ~0.5 s per run).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/test_files.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using rubble::test::ReadText;

class Sweep : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("rubble_sweep_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  // A sweep file over the small frame with `body` appended (grid, set, boundary tables).
  std::string Write(const std::string& name, const std::string& body) const {
    const fs::path p = dir_ / name;
    std::ofstream out(p);
    out << "base = \"" << RUBBLE_SOURCE_DIR << "/examples/frame-column-removal.toml\"\n" << body;
    return p.string();
  }
  // relax_t_max: 0.05 s stops the equilibration early (cheap), which leaves alpha_u_I
  // undecided; a bisection of alpha_u_I needs an equilibrium that converges.
  static std::string SmallFrame(double t_end, double relax_t_max = 0.05) {
    return "\"frame.cells\" = [2, 1, 1]\n\"protocol.remove\" = [[1, 0, 1]]\n"
           "\"protocol.relax_t_max\" = " +
           std::to_string(relax_t_max) + "\n\"simulation.t_end\" = " + std::to_string(t_end) + "\n";
  }
  // Runs `PREFIX rubble sweep ARGS`; returns the exit status, stderr in *err.
  int Run(const std::string& args, std::string* err = nullptr, const std::string& prefix = "") {
    const fs::path e = dir_ / "stderr.txt";
    const std::string cmd =
        prefix + " '" + RUBBLE_BINARY + "' sweep " + args + " 2>'" + e.string() + "' >/dev/null";
    const int status = std::system(cmd.c_str());
    if (err) *err = ReadText(e);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // A sweep file of `body` is refused before any run: exit 2, one line that names `what`.
  void ExpectRefused(const std::string& body, const std::string& what) {
    const std::string file = Write("bad.toml", body);
    const fs::path out = dir_ / "bad_out";
    std::string err;
    EXPECT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 2) << body;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find(what), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out / "runs")) << body;
  }
  // A bisection of the small frame at one beta for `find` (and `extra` boundary keys): runs it,
  // checks boundaries.csv's header (beta, then each boundary with its bracket) and returns its
  // one row; the runs' table in *table.
  std::vector<std::string> Bisect(const std::string& beta, const std::string& high,
                                  const std::vector<std::string>& find, Json* table) {
    std::string list, extra;
    std::vector<std::string> header{"beta"};
    for (const std::string& k : find) {
      list += (list.empty() ? "\"" : ", \"") + k + "\"";
      header.insert(header.end(), {k, k + "_low", k + "_high"});
    }
    const std::string file =
        Write("b.toml", "[grid]\n\"frame.beta\" = [" + beta + "]\n[set]\n" + SmallFrame(2.0, 1.0) +
                            "[boundary]\nkey = \"frame.alpha\"\nlow = 0.3\nhigh = " + high +
                            "\ntolerance = 0.1\nfind = [" + list + "]\n");
    const fs::path out = dir_ / "out";
    std::string err;
    EXPECT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
    const auto b = Table(out / "boundaries.csv");
    EXPECT_EQ(b.size(), 2u) << ReadText(out / "boundaries.json");
    if (b.size() != 2u) return {};
    EXPECT_EQ(b[0], header);
    *table = Json::parse(ReadText(out / "table.json"));
    return b[1];
  }
  // table.csv without the columns of how a run went, not what it found: wall_s, cpu_s,
  // node_steps_per_s and threads ("auto" gives a point run alone every core).
  static std::vector<std::vector<std::string>> Table(const fs::path& csv) {
    std::vector<std::vector<std::string>> rows;
    std::istringstream in(ReadText(csv));
    std::string line;
    std::vector<int> keep;
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      std::string c;
      while (std::getline(ss, c, ',')) cells.push_back(c);
      if (line.back() == ',') cells.push_back("");
      if (rows.empty()) {
        for (int i = 0; i < static_cast<int>(cells.size()); ++i) {
          if (cells[i] != "wall_s" && cells[i] != "cpu_s" && cells[i] != "node_steps_per_s" &&
              cells[i] != "threads") {
            keep.push_back(i);
          }
        }
      }
      std::vector<std::string> kept;
      for (int i : keep) kept.push_back(i < static_cast<int>(cells.size()) ? cells[i] : "");
      rows.push_back(kept);
    }
    return rows;
  }
  fs::path dir_;
};

const char* kGrid = "[grid]\n\"frame.alpha\" = [0.6, 1.2]\n\"frame.beta\" = [0.0, 0.2]\n[set]\n";

TEST_F(Sweep, GridWritesOneRowPerPointAndResumesWithoutRunningAgain) {
  const std::string file = Write("grid.toml", kGrid + SmallFrame(0.3));
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "' --jobs 2", &err), 0) << err;
  const Json table = Json::parse(ReadText(out / "table.json"));
  ASSERT_EQ(table["rows"].size(), 4u);
  // The first grid key varies slowest; every point has its run file and a finished status.
  const double alpha[] = {0.6, 0.6, 1.2, 1.2}, beta[] = {0.0, 0.2, 0.0, 0.2};
  for (int i = 0; i < 4; ++i) {
    const Json& r = table["rows"][i];
    EXPECT_DOUBLE_EQ(r["frame.alpha"].get<double>(), alpha[i]);
    EXPECT_DOUBLE_EQ(r["frame.beta"].get<double>(), beta[i]);
    EXPECT_EQ(r["status"], "completed");
    EXPECT_TRUE(fs::exists(out / r["run_file"].get<std::string>()));
    EXPECT_TRUE(r["failed"].is_number());
    EXPECT_EQ(r["threads"], 1);  // the default
  }
  // alpha = 0.6, beta = 0 cannot carry the service load on this frame; alpha = 1.2, beta = 0.2
  // loses the column without any further failure.
  EXPECT_EQ(table["rows"][0]["service_status"], "failed");
  EXPECT_EQ(table["rows"][0]["failed_after_removal"], 0);
  EXPECT_EQ(table["rows"][3]["failed"], 0);
  EXPECT_EQ(table["rows"][3]["robust"], true);
  const auto csv = Table(out / "table.csv");
  ASSERT_EQ(csv.size(), 5u);  // header + 4 rows
  EXPECT_EQ(csv[0][0], "id");
  EXPECT_EQ(csv[0][1], "frame.alpha");

  // Again: nothing runs, the table is the same, byte for byte.
  const std::string before = ReadText(out / "table.csv");
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  EXPECT_EQ(ReadText(out / "table.csv"), before);
  int resumed = 0;
  for (std::size_t p = err.find("(done before)"); p != std::string::npos;
       p = err.find("(done before)", p + 1))
    ++resumed;
  EXPECT_EQ(resumed, 4) << err;

  // A point that was killed (no row file) is run again, and only it.
  fs::remove(out / "runs" / "p002.row.json");
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  std::istringstream lines(err);
  int reran = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.find("done before") == std::string::npos && line.find(" p0") != std::string::npos) {
      ++reran;
      EXPECT_NE(line.find("p002 frame.alpha=1.2 frame.beta=0.0: completed"), std::string::npos)
          << line;
    }
  }
  EXPECT_EQ(reran, 1) << err;
  EXPECT_EQ(Table(out / "table.csv"), csv);
}

// [ensemble]: members perturbed runs per grid point (protocol.seed = 1..members, the last and
// fastest axis), and DIR/ensemble.csv with the class shares and the measures' mean and sd.
TEST_F(Sweep, EnsembleRunsMembersAndSummarisesThem) {
  const std::string file =
      Write("e.toml", "[grid]\n\"frame.alpha\" = [0.6, 1.2]\n\"frame.beta\" = [0.2]\n[set]\n" +
                          SmallFrame(0.3) + "[ensemble]\nmembers = 3\nperturbation = 1e-3\n");
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "' --jobs 2", &err), 0) << err;
  const Json table = Json::parse(ReadText(out / "table.json"));
  ASSERT_EQ(table["rows"].size(), 6u);
  // Members vary slowest: member 1 of every point, then member 2, ...
  std::vector<std::vector<const Json*>> at(2);
  for (int i = 0; i < 6; ++i) {
    const Json& r = table["rows"][i];
    EXPECT_EQ(r["protocol.seed"], i / 2 + 1);
    EXPECT_DOUBLE_EQ(r["frame.alpha"].get<double>(), i % 2 == 0 ? 0.6 : 1.2);
    EXPECT_EQ(r["status"], "completed");
    at[i % 2].push_back(&r);
  }
  const Json e = Json::parse(ReadText(out / "ensemble.json"));
  ASSERT_EQ(e["points"].size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const Json& p = e["points"][k];
    EXPECT_EQ(p["members"], 3);
    EXPECT_EQ(p["classified"], 3);
    EXPECT_NEAR(
        p["p_total"].get<double>() + p["p_partial"].get<double>() + p["p_none"].get<double>(), 1.0,
        1e-12);
    double sum = 0, ss = 0;
    for (const Json* r : at[k]) sum += (*r)["failed"].get<double>();
    const double mean = sum / 3;
    for (const Json* r : at[k]) {
      const double d = (*r)["failed"].get<double>() - mean;
      ss += d * d;
    }
    EXPECT_NEAR(p["failed"]["mean"].get<double>(), mean, 1e-9);
    EXPECT_NEAR(p["failed"]["sd"].get<double>(), std::sqrt(ss / 2), 1e-9);
  }
  const auto csv = Table(out / "ensemble.csv");
  ASSERT_EQ(csv.size(), 3u);  // header + 2 points
  EXPECT_EQ(csv[0][0], "frame.alpha");
  EXPECT_EQ(csv[0][1], "frame.beta");
  EXPECT_EQ(csv[0][2], "members");
  // The ensemble's figures: DR with the members' spread, the phase diagram by majority class.
  if (err.find("built without the renderer") == std::string::npos) {
    for (const char* png : {"dr_alpha.png", "phase_ensemble.png"}) {
      const std::string bytes = ReadText(out / png);
      ASSERT_GT(bytes.size(), 8u) << png;
      EXPECT_EQ(bytes.substr(1, 3), "PNG") << png;
    }
  }
}

// A grid over one key whose values are not numbers (here removal scenarios): a row per value
// with the value's TOML text, and DIR/dr_by_KEY.png, DR per value on labelled ticks.
TEST_F(Sweep, GridOverRemovalScenariosDrawsDrPerScenario) {
  const std::string file = Write(
      "s.toml",
      "[grid]\n\"protocol.remove\" = [[\"corner\"], [[1, 0, 1]]]\n[set]\n"
      "\"frame.cells\" = [2, 1, 1]\n\"protocol.relax_t_max\" = 0.05\n\"simulation.t_end\" = 0.3\n");
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  const Json table = Json::parse(ReadText(out / "table.json"));
  ASSERT_EQ(table["rows"].size(), 2u);
  EXPECT_NE(table["rows"][0]["protocol.remove"].get<std::string>().find("corner"),
            std::string::npos);
  for (const Json& r : table["rows"]) EXPECT_TRUE(r["dr"].is_number()) << r.dump();
  if (err.find("built without the renderer") == std::string::npos) {
    const std::string bytes = ReadText(out / "dr_by_protocol.remove.png");
    ASSERT_GT(bytes.size(), 8u);
    EXPECT_EQ(bytes.substr(1, 3), "PNG");
    EXPECT_FALSE(fs::exists(out / "phase_diagram.png"));  // no alpha and beta axes
  }
}

// An ensemble grows by resuming with more members: the members run before are kept (their
// files untouched), only the new ones run, and the summary counts them all.
TEST_F(Sweep, EnsembleGrowsWhenResumedWithMoreMembers) {
  const std::string body = "[grid]\n\"frame.alpha\" = [0.6, 1.2]\n[set]\n\"frame.beta\" = 0.2\n" +
                           SmallFrame(0.2) + "[ensemble]\nperturbation = 1e-3\n";
  const fs::path out = dir_ / "out";
  std::string err;
  const std::string two = Write("two.toml", body + "members = 2\n");
  ASSERT_EQ(Run("'" + two + "' -o '" + out.string() + "'", &err), 0) << err;
  const std::string first = ReadText(out / "runs" / "p003.row.json");
  const auto stamp = fs::last_write_time(out / "runs" / "p003.h5");
  const std::string three = Write("three.toml", body + "members = 3\n");
  ASSERT_EQ(Run("'" + three + "' -o '" + out.string() + "'", &err), 0) << err;
  int kept = 0;
  for (std::size_t p = err.find("(done before)"); p != std::string::npos;
       p = err.find("(done before)", p + 1))
    ++kept;
  EXPECT_EQ(kept, 4) << err;
  EXPECT_EQ(ReadText(out / "runs" / "p003.row.json"), first);
  EXPECT_EQ(fs::last_write_time(out / "runs" / "p003.h5"), stamp);
  const Json table = Json::parse(ReadText(out / "table.json"));
  ASSERT_EQ(table["rows"].size(), 6u);
  EXPECT_EQ(table["rows"][4]["protocol.seed"], 3);
  const Json e = Json::parse(ReadText(out / "ensemble.json"));
  ASSERT_EQ(e["points"].size(), 2u);
  EXPECT_EQ(e["points"][0]["members"], 3);
  // Another perturbation is another sweep.
  const std::string other = Write(
      "other.toml", std::string(body).replace(body.find("1e-3"), 4, "2e-3") + "members = 3\n");
  EXPECT_EQ(Run("'" + other + "' -o '" + out.string() + "'", &err), 2);
  EXPECT_NE(err.find("holds another sweep"), std::string::npos) << err;
}

// A run that ended because its file could not be written (a full disk) says nothing about its
// point: the resume runs it again and keeps the others.
TEST_F(Sweep, ResumeRedoesARunThatEndedByAWriteError) {
  const std::string file =
      Write("s.toml", "[grid]\n\"frame.alpha\" = [0.6, 1.2]\n[set]\n" + SmallFrame(0.2));
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  const fs::path row = out / "runs" / "p001.row.json";
  const Json done = Json::parse(ReadText(row));
  ASSERT_EQ(done["status"], "completed");
  Json broken = done;
  broken["status"] = "failed: write error: p001.h5: No space left on device";
  broken["exit_code"] = 1;
  broken["end_phase"] = "write-error";
  std::ofstream(row) << broken.dump(1) << "\n";
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  EXPECT_NE(err.find("p001 ended by a write error before: run again"), std::string::npos) << err;
  EXPECT_NE(err.find("p000 frame.alpha=0.6: completed"), std::string::npos) << err;
  EXPECT_NE(err.find("(done before)"), std::string::npos) << err;
  const Json again = Json::parse(ReadText(row));
  EXPECT_EQ(again["status"], "completed");
  EXPECT_EQ(again["end_phase"], done["end_phase"]);
  EXPECT_EQ(again["failed"], done["failed"]);
  const Json table = Json::parse(ReadText(out / "table.json"));
  ASSERT_EQ(table["rows"].size(), 2u);
  EXPECT_EQ(table["rows"][1]["status"], "completed");
}

// The debris columns are `rubble analyze`'s debris field of the run's last frame.
TEST_F(Sweep, DebrisColumnsAreTheAnalysisOfTheRunFile) {
  const std::string file = Write(
      "s.toml", "[grid]\n\"frame.alpha\" = [0.6]\n[set]\n\"frame.beta\" = 0.2\n" + SmallFrame(0.6));
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  const Json row = Json::parse(ReadText(out / "runs" / "p000.row.json"));
  const fs::path report = dir_ / "report.json";
  const std::string cmd = std::string("'") + RUBBLE_BINARY + "' analyze --no-history '" +
                          (out / "runs" / "p000.h5").string() + "' --json '" + report.string() +
                          "' >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const Json debris = Json::parse(ReadText(report))["debris"];
  EXPECT_EQ(row["debris_outside_fraction"], debris["mass_outside_fraction_of_total"]) << row;
  EXPECT_EQ(row["debris_max_distance"], debris["max_distance_outside_m"]) << row;
  EXPECT_EQ(row["debris_pile_height"], debris["rest_pile_height_m"]) << row;
  EXPECT_TRUE(row["debris_outside_fraction"].is_number() && row["debris_max_distance"].is_number())
      << row;
  const std::string csv = ReadText(out / "table.csv");
  const std::string header = csv.substr(0, csv.find('\n'));
  EXPECT_NE(header.find(",debris_outside_fraction,debris_max_distance,debris_pile_height,"),
            std::string::npos)
      << header;
}

TEST_F(Sweep, BadEnsembleFailsWithOneLine) {
  for (const std::string& body :
       {std::string("[ensemble]\nmembers = 0\nperturbation = 1e-3\n"),
        std::string("[ensemble]\nmembers = 2\n"),
        std::string("[ensemble]\nmembers = 2\nperturbation = -1.0\n"),
        std::string("[ensemble]\nmembers = 2\nperturbation = 1e-3\nspread = 1\n"),
        std::string("[grid]\n\"protocol.seed\" = [1, 2]\n[ensemble]\nmembers = 2\n"
                    "perturbation = 1e-3\n"),
        std::string("[ensemble]\nmembers = 2\nperturbation = 1e-3\n[boundary]\n"
                    "find = [\"alpha_c_D\"]\n")}) {
    ExpectRefused(body, "ensemble");
  }
}

// alpha_u_I is decided only by an equilibrium that converged: a relaxation cut by
// protocol.relax_t_max while the frame still moves leaves the boundary undecided, never "holds".
TEST_F(Sweep, UnconvergedEquilibriumLeavesAlphaUIUndecided) {
  const std::string file =
      Write("u.toml",
            "[grid]\n\"frame.beta\" = [0.0]\n[set]\n\"frame.cells\" = [2, 1, 1]\n"
            "\"protocol.remove\" = [[1, 0, 1]]\n\"protocol.relax_t_max\" = 0.004\n"
            "\"simulation.t_end\" = 1.0\n[boundary]\nkey = \"frame.alpha\"\nlow = 0.3\n"
            "high = 2.0\nfind = [\"alpha_u_I\"]\n");
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
  const Json b = Json::parse(ReadText(out / "boundaries.json"));
  ASSERT_EQ(b["boundaries"].size(), 1u);
  const Json& r = b["boundaries"][0];
  EXPECT_TRUE(r["estimate"].is_null()) << r;
  EXPECT_NE(r["note"].get<std::string>().find("undecided"), std::string::npos) << r;
  EXPECT_NE(r["note"].get<std::string>().find("relax_t_max"), std::string::npos) << r;
  const Json table = Json::parse(ReadText(out / "table.json"));
  bool unconverged = false;
  for (const Json& row : table["rows"]) unconverged |= row["equilibrium_converged"] == false;
  EXPECT_TRUE(unconverged);
}

TEST_F(Sweep, BadKeyOrValueFailsBeforeAnyRunWithOneLine) {
  for (const std::string& body :
       {std::string("[grid]\n\"frame.alpah\" = [0.6]\n"),
        std::string("[grid]\n\"frame.alpha\" = [-1.0]\n"),
        std::string("[grid]\n\"frame.alpha\" = 0.6\n"),
        std::string("[boundary]\nfind = [\"alpha_x\"]\n"), std::string("colour = 1\n")}) {
    ExpectRefused(body, "bad.toml");
  }
}

TEST_F(Sweep, ExampleSweepFilesAreValid) {
  std::string err;
  const std::string ex = std::string(RUBBLE_SOURCE_DIR) + "/examples/";
  EXPECT_EQ(
      Run("'" + ex + "sweep-boundaries.toml' -o '" + (dir_ / "b").string() + "' --dry-run", &err),
      0)
      << err;
  EXPECT_EQ(
      Run("'" + ex + "sweep-alpha-beta.toml' -o '" + (dir_ / "g").string() + "' --dry-run", &err),
      0)
      << err;
  int checked = 0;  // every other sweep file of examples/
  for (const auto& entry : fs::directory_iterator(ex)) {
    const std::string f = entry.path().filename().string();
    if (f.rfind("sweep-", 0) != 0 || entry.path().extension() != ".toml") continue;
    EXPECT_EQ(
        Run("'" + entry.path().string() + "' -o '" + (dir_ / "s").string() + "' --dry-run", &err),
        0)
        << f << ": " << err;
    ++checked;
  }
  EXPECT_GE(checked, 9);
  EXPECT_FALSE(fs::exists(dir_ / "b"));  // a dry run writes nothing
}

TEST_F(Sweep, DirectoryOfAnotherSweepIsRefused) {
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(
      Run("'" + Write("a.toml", "[grid]\n\"frame.alpha\" = [1.2]\n[set]\n" + SmallFrame(0.1)) +
              "' -o '" + out.string() + "'",
          &err),
      0)
      << err;
  EXPECT_EQ(
      Run("'" + Write("b.toml", "[grid]\n\"frame.alpha\" = [1.3]\n[set]\n" + SmallFrame(0.1)) +
              "' -o '" + out.string() + "'",
          &err),
      2);
  EXPECT_NE(err.find("holds another sweep"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

// A resumed sweep whose base scene changed would mix points of two scenes in one table: the
// manifest's digest of the base refuses it; a manifest written before digests is taken as is,
// with a warning, and gets the digest.
TEST_F(Sweep, ResumeAfterTheBaseSceneChangedIsRefused) {
  const fs::path base = dir_ / "base.toml";
  fs::copy_file(std::string(RUBBLE_SOURCE_DIR) + "/examples/frame-column-removal.toml", base);
  const fs::path sweep = dir_ / "own_base.toml";
  {
    std::ofstream out(sweep);
    out << "base = \"base.toml\"\n[grid]\n\"frame.alpha\" = [1.2]\n[set]\n" << SmallFrame(0.05);
  }
  const fs::path out = dir_ / "out";
  const std::string args = "'" + sweep.string() + "' -o '" + out.string() + "' --no-plots";
  std::string err;
  ASSERT_EQ(Run(args, &err), 0) << err;
  const std::string manifest = ReadText(out / "sweep.json");
  ASSERT_NE(manifest.find("\"base_digest\""), std::string::npos) << manifest;
  EXPECT_EQ(Run(args, &err), 0) << err;  // the same scene: resumes (nothing left to run)
  {
    std::ofstream app(base, std::ios::app);
    app << "# edited after the sweep started\n";
  }
  EXPECT_EQ(Run(args, &err), 2);
  EXPECT_NE(err.find("another version of the base scene"), std::string::npos) << err;
  EXPECT_NE(err.find("base.toml"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  // A manifest without the digest (an older rubble): accepted, with a warning, and updated.
  nlohmann::ordered_json m = nlohmann::ordered_json::parse(manifest);  // the key order kept
  m.erase("base_digest");
  {
    std::ofstream o(out / "sweep.json");
    o << m.dump(1) << "\n";
  }
  EXPECT_EQ(Run(args, &err), 0) << err;
  EXPECT_NE(err.find("predates base-scene digests"), std::string::npos) << err;
  EXPECT_NE(ReadText(out / "sweep.json").find("\"base_digest\""), std::string::npos);
  EXPECT_EQ(Run(args, &err), 0) << err;
  EXPECT_EQ(err.find("predates"), std::string::npos) << err;
}

TEST_F(Sweep, TwoMpiRanksGiveTheLocalTable) {
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) {
    GTEST_FAIL() << "mpirun not found: scripts/install-deps.sh installs openmpi-bin";
  }
  const std::string file = Write("grid.toml", kGrid + SmallFrame(0.3));
  std::string err;
  ASSERT_EQ(Run("'" + file + "' -o '" + (dir_ / "local").string() + "' --jobs 2", &err), 0) << err;
  ASSERT_EQ(Run("'" + file + "' -o '" + (dir_ / "mpi").string() + "'", &err,
                "mpirun --allow-run-as-root --oversubscribe -n 2"),
            0)
      << err;
  EXPECT_EQ(Table(dir_ / "mpi" / "table.csv"), Table(dir_ / "local" / "table.csv"));
  // Both ranks ran points: each prints its own progress counter from [1].
  EXPECT_GE(std::count(err.begin(), err.end(), '['), 4) << err;
}

TEST_F(Sweep, BisectionBracketsBothBoundariesWithinTheTolerance) {
  Json table;
  const std::vector<std::string> b = Bisect("0.0", "2.0", {"alpha_u_I", "alpha_c_D"}, &table);
  ASSERT_EQ(b.size(), 7u);
  const double u = std::stod(b[1]), u_lo = std::stod(b[2]), u_hi = std::stod(b[3]);
  const double c_lo = std::stod(b[5]), c_hi = std::stod(b[6]);
  EXPECT_LT(u_lo, u_hi);
  EXPECT_LE(u_hi - u_lo, 0.1 + 1e-9);
  EXPECT_NEAR(u, 0.5 * (u_lo + u_hi), 1e-6);
  EXPECT_LE(c_hi - c_lo, 0.1 + 1e-9);
  EXPECT_NEAR(std::stod(b[4]), 0.5 * (c_lo + c_hi), 1e-6);
  // The removal cannot be survived by a frame that fails before it.
  EXPECT_GE(c_hi, u_lo);
  // The bracketing runs are in the table: at the low end the structure fails, at the high end
  // it holds.
  bool low_seen = false, high_seen = false;
  for (const Json& r : table["rows"]) {
    const double a = r["frame.alpha"].get<double>();
    if (r["boundary"] == "alpha_u_I" && std::abs(a - u_lo) < 1e-6) {
      low_seen = true;
      EXPECT_EQ(r["service_status"], "failed");
    }
    if (r["boundary"] == "alpha_c_D" && std::abs(a - c_hi) < 1e-6) {
      high_seen = true;
      EXPECT_EQ(r["failed_after_removal"], 0);
      EXPECT_NE(r["service_status"], "failed");
    }
  }
  EXPECT_TRUE(low_seen && high_seen);
}

// threads = "auto": a point that runs alone (a lone bisection chain's every step) gets every
// core, as OMP_NUM_THREADS, and a small model still runs on one (rubble run's rule below 1,000
// nodes); a pinned count is passed as --threads; anything else is refused in one line.
TEST_F(Sweep, AutoThreadsGiveAPointRunAloneEveryCore) {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  auto threads_of = [&](const std::string& name, const std::string& head,
                        const std::string& cells) {
    const std::string file =
        Write(name + ".toml",
              head + "[grid]\n\"frame.alpha\" = [0.6]\n[set]\n\"frame.cells\" = " + cells +
                  "\n\"protocol.remove\" = [[1, 0, 1]]\n\"simulation.t_end\" = 0.002\n");
    std::string err;
    EXPECT_EQ(Run("'" + file + "' -o '" + (dir_ / name).string() + "'", &err), 0) << err;
    const Json rows = Json::parse(ReadText(dir_ / name / "table.json"))["rows"];
    return rows.size() == 1 ? rows[0]["threads"] : Json();
  };
  EXPECT_EQ(threads_of("large", "threads = \"auto\"\n", "[3, 2, 1]"), cores);  // 2,024 nodes
  EXPECT_EQ(threads_of("small", "threads = \"auto\"\n", "[1, 1, 1]"), 1);
  EXPECT_EQ(threads_of("pinned", "threads = 1\n", "[3, 2, 1]"), 1);
  EXPECT_EQ(threads_of("default", "", "[3, 2, 1]"), 1);
  ExpectRefused("threads = \"many\"\n", "'threads'");
}

// relax_retries: a point whose service relaxation stopped at relax_t_max still moving is run
// again at the same value, relaxed longer, instead of ending the bisection undecided.
TEST_F(Sweep, UnrelaxedPointsRunAgainRelaxedLonger) {
  auto bisect = [&](const std::string& name, const std::string& retries) {
    const std::string file =
        Write(name + ".toml", "[grid]\n\"frame.beta\" = [0.0]\n[set]\n" + SmallFrame(2.0, 0.05) +
                                  "[boundary]\nkey = \"frame.alpha\"\nlow = 0.3\nhigh = 2.0\n"
                                  "tolerance = 0.1\nfind = [\"alpha_u_I\"]\n" +
                                  retries);
    const fs::path out = dir_ / name;
    std::string err;
    EXPECT_EQ(Run("'" + file + "' -o '" + out.string() + "'", &err), 0) << err;
    return std::make_pair(Json::parse(ReadText(out / "boundaries.json")),
                          Json::parse(ReadText(out / "table.json")));
  };
  const auto [once, once_table] = bisect("once", "");
  ASSERT_EQ(once["boundaries"].size(), 1u) << once;
  EXPECT_NE(once["boundaries"][0]["note"].get<std::string>().find("undecided"), std::string::npos)
      << once;
  const auto [retried, table] = bisect("retried", "relax_retries = [1.0]\n");
  ASSERT_EQ(retried["boundaries"].size(), 1u) << retried;
  const Json& b = retried["boundaries"][0];
  EXPECT_EQ(b["note"], "bracketed") << b;
  EXPECT_LE(b["high"].get<double>() - b["low"].get<double>(), 0.1 + 1e-9) << b;
  int reruns = 0;
  for (const Json& r : table["rows"]) {
    const std::string id = r["id"];
    if (id.size() > 3 && id.substr(id.size() - 3) == "-r1") {
      ++reruns;
      EXPECT_EQ(r["equilibrium_converged"], true) << r;
    }
  }
  EXPECT_GT(reruns, 0) << table;
}

// alpha_y_I, first yield under the service load applied statically: its runs solve the static
// equilibrium and stop there; below it the frame yields (or fails), above it stays intact, and
// it lies above alpha_u_I (a frame that fails in service has yielded before).
TEST_F(Sweep, BisectionFindsAlphaYIAboveAlphaUI) {
  Json table;
  const std::vector<std::string> b = Bisect("0.2", "3.0", {"alpha_u_I", "alpha_y_I"}, &table);
  ASSERT_EQ(b.size(), 7u);
  ASSERT_FALSE(b[4].empty());
  const double u_hi = std::stod(b[3]);
  const double y_lo = std::stod(b[5]), y_hi = std::stod(b[6]);
  EXPECT_LE(y_hi - y_lo, 0.1 + 1e-9);
  EXPECT_GE(y_hi, u_hi);
  bool low_seen = false, high_seen = false;
  for (const Json& r : table["rows"]) {
    if (r["boundary"] != "alpha_y_I") continue;
    // Stopped at the service equilibrium, at the first yield or at a failure of the static solve.
    EXPECT_TRUE(r["end_phase"] == "equilibrium" || r["end_phase"] == "yield" ||
                r["end_phase"] == "service-failure")
        << r;
    const double a = r["frame.alpha"].get<double>();
    if (std::abs(a - y_lo) < 1e-6) {
      low_seen = true;
      EXPECT_TRUE(r["service_status"] == "plasticised" || r["service_status"] == "failed") << r;
      if (r["service_status"] == "plasticised") {
        EXPECT_EQ(r["end_phase"], "yield") << r;
      }
    }
    if (std::abs(a - y_hi) < 1e-6) {
      high_seen = true;
      EXPECT_EQ(r["service_status"], "intact") << r;
      EXPECT_EQ(r["equilibrium_converged"], true) << r;
    }
  }
  EXPECT_TRUE(low_seen && high_seen);
}

// The stability limit by bisection on dt: the cantilever with velocity Verlet. The low end runs
// clean, the high end blows up; the limit lies above the derived step (5.255e-5 s, safety 1)
// and below 4 times it (docs/ACCURACY.md: 2.46 times measured).
TEST_F(Sweep, StabilityBisectionFindsTheLargestStableStep) {
  const fs::path file = dir_ / "s.toml";
  {
    std::ofstream out(file);
    out << "base = \"" << RUBBLE_SOURCE_DIR << "/examples/cantilever.toml\"\n"
        << "[grid]\n\"simulation.integrator\" = [\"verlet\"]\n"
        << "[set]\n\"simulation.t_end\" = 0.25\n\"simulation.output_interval\" = 0.05\n"
        << "[boundary]\nkey = \"simulation.dt\"\ntolerance = 4e-6\nfind = [\"stable\"]\n"
        << "[boundary.bracket]\nstable = [2e-5, 3e-4]\n";
  }
  const fs::path out = dir_ / "out";
  std::string err;
  ASSERT_EQ(Run("'" + file.string() + "' -o '" + out.string() + "'", &err), 0) << err;
  const auto b = Table(out / "boundaries.csv");
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b[0], (std::vector<std::string>{"integrator", "stable", "stable_low", "stable_high"}));
  const double lo = std::stod(b[1][2]), hi = std::stod(b[1][3]);
  EXPECT_LE(hi - lo, 4e-6 * (1 + 1e-9));
  EXPECT_GT(lo, 5.255e-5);  // the derived step has a margin
  EXPECT_LT(hi, 4 * 5.255e-5);
  // The run just above the limit blew up (exit 1, "blow-up"); the one just below ran clean.
  const Json table = Json::parse(ReadText(out / "table.json"));
  bool low_seen = false, high_seen = false;
  for (const Json& r : table["rows"]) {
    const double v = r["simulation.dt"].get<double>();
    if (std::abs(v - lo) < 1e-6) {
      low_seen = true;
      EXPECT_EQ(r["exit_code"], 0);
    }
    if (std::abs(v - hi) < 1e-6) {
      high_seen = true;
      EXPECT_EQ(r["end_phase"], "blow-up");
      EXPECT_EQ(r["exit_code"], 1);
    }
  }
  EXPECT_TRUE(low_seen && high_seen);
}

}  // namespace
