// AnalyzeRun on hand-made run files, and `rubble analyze` on good and bad files.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "analysis/scenes.hpp"
#include "common/test_files.hpp"
#include "rubble/analysis/report.hpp"

namespace rubble::analysis {
namespace {

using rubble::test::ScopedDir;
using testing::SceneA;
using testing::SceneB;

constexpr double kTol = 1e-12;

using rubble::test::ReadText;

int CountLines(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n' ? 1 : 0;
  return lines;
}

// Runs `rubble analyze ARGS`, capturing stdout and stderr; returns the exit status.
int RunAnalyze(const ScopedDir& dir, const std::string& args, std::string* out, std::string* err) {
  const std::string out_path = dir.File("stdout.txt"), err_path = dir.File("stderr.txt");
  const std::string cmd = std::string("'") + RUBBLE_BINARY + "' analyze " + args + " >'" +
                          out_path + "' 2>'" + err_path + "'";
  const int status = std::system(cmd.c_str());
  if (out) *out = ReadText(out_path);
  if (err) *err = ReadText(err_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(AnalyzeRun, SceneAFragmentsFromTheRunFile) {
  const ScopedDir dir;
  const SceneA scene;
  const std::string path = dir.File("a.h5");
  {
    RunWriter w(path, scene.run);
    w.Append(testing::MakeFrame(scene.run, 0.0, scene.failure_time));
    w.Append(scene.Final());
    w.Close("completed");
  }
  const AnalysisReport r = AnalyzeRun(path);
  EXPECT_EQ(r.frames, 2);
  EXPECT_EQ(r.frame, 1);
  EXPECT_DOUBLE_EQ(r.time, 1.0);
  ASSERT_EQ(r.fragments.fragments.size(), 4u);
  EXPECT_NEAR(r.fragments.total_mass, 35, kTol);
  EXPECT_NEAR(r.fragments.fragment_mass, 15, kTol);
  EXPECT_NEAR(r.fragments.SingleSphereShare(), 0.6, kTol);
  EXPECT_FALSE(r.dr_available);
  EXPECT_EQ(r.classification.extent, CollapseClass::kUnknown);
  EXPECT_FALSE(r.mechanisms.available);

  AnalyzeOptions first;
  first.frame = 0;
  const AnalysisReport r0 = AnalyzeRun(path, first);
  EXPECT_EQ(r0.fragments.fragments.size(), 3u);  // the 4 + 4 kg pair still joined
}

TEST(AnalyzeRun, SceneBDemolitionClassificationAndHistory) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string path = dir.File("b.h5");
  scene.Write(path);
  const AnalysisReport r = AnalyzeRun(path);
  ASSERT_TRUE(r.dr_available);
  EXPECT_DOUBLE_EQ(r.dr.total, 0.5);
  EXPECT_EQ(r.dr.per_storey, (std::vector<double>{0.5, 0.5}));
  EXPECT_DOUBLE_EQ(r.drop_threshold, 0.5);
  EXPECT_EQ(r.history.total, (std::vector<double>{0.0, 0.25, 0.5}));
  EXPECT_EQ(r.history.per_storey[0], (std::vector<double>{0.0, 0.5, 0.5}));
  EXPECT_EQ(r.history.component_updates, 3);

  EXPECT_EQ(r.extras.failure_cause.size(), scene.run.NumElements());
  EXPECT_EQ(r.extras.end_phase.value_or(""), "rest");
  EXPECT_EQ(r.classification.end, EndPhase::kRest);
  EXPECT_EQ(r.classification.service, ServiceStatus::kIntact);
  EXPECT_DOUBLE_EQ(r.extras.removal_time.value_or(0), SceneB::kRemoval);
  EXPECT_EQ(r.classification.extent, CollapseClass::kPartial);
  EXPECT_TRUE(r.classification.intact_under_service.value_or(false));
  EXPECT_DOUBLE_EQ(r.failures.first_failure_after_removal, 0.2);
  EXPECT_EQ(r.failures.removed, 2);
  EXPECT_EQ(r.failures.failed, 2);

  // The removed column's free spheres are neither structure nor rubble.
  EXPECT_EQ(r.fragments.excluded_node_count, 2);
  // Fragments: panel 1's four slab nodes (tie failed).
  ASSERT_EQ(r.fragments.fragments.size(), 1u);
  EXPECT_EQ(r.fragments.fragments[0].node_count, 4);
  EXPECT_NEAR(r.energy.max_relative_closure_error, 0.04, kTol);
}

TEST(AnalyzeRun, FileWithoutOptionalDataStillAnalyses) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string path = dir.File("b.h5");
  scene.Write(path, /*with_extras=*/false);
  const AnalysisReport r = AnalyzeRun(path);
  EXPECT_TRUE(r.extras.failure_cause.empty());
  EXPECT_FALSE(r.extras.removal_time.has_value());
  EXPECT_FALSE(r.classification.intact_under_service.has_value());
  EXPECT_EQ(r.failures.removed, 0);
  EXPECT_EQ(r.failures.failed, 4);  // without causes or removal time, the removal is a failure
  EXPECT_DOUBLE_EQ(r.dr.total, 0.5);
}

TEST(AnalyzeRun, FrameOutOfRangeIsAnInputError) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string path = dir.File("b.h5");
  scene.Write(path);
  AnalyzeOptions options;
  options.frame = 3;
  EXPECT_THROW(AnalyzeRun(path, options), InputError);
  options.frame = -4;
  EXPECT_THROW(AnalyzeRun(path, options), InputError);
  options.frame = -3;
  EXPECT_EQ(AnalyzeRun(path, options).frame, 0);
}

TEST(AnalyzeRun, JsonAndCsvHoldTheNumbers) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string path = dir.File("b.h5");
  scene.Write(path);
  const AnalysisReport r = AnalyzeRun(path);
  std::ostringstream json, csv;
  WriteReportJson(r, json);
  const auto j = nlohmann::ordered_json::parse(json.str());  // throws unless valid JSON
  EXPECT_EQ(j.at("format"), "rubble-analysis");
  EXPECT_EQ(j.at("format_version"), 1);
  EXPECT_EQ(j.at("demolition").at("dr"), 0.5);
  EXPECT_EQ(j.at("demolition").at("lost_panels"), 2);
  EXPECT_EQ(j.at("classification").at("collapse"), "partial");
  EXPECT_EQ(j.at("failures").at("first_failure_after_removal"), 0.2);
  EXPECT_EQ(j.at("classification").at("first_failure_after_removal"), 0.2);
  EXPECT_EQ(j.at("run").at("end_phase"), "rest");
  EXPECT_EQ(j.at("run").at("service_status"), "intact");
  EXPECT_TRUE(j.at("classification").at("intact_under_service").get<bool>());
  // The top-level sections, in the order they are written.
  std::vector<std::string> keys;
  for (const auto& [key, value] : j.items()) keys.push_back(key);
  const std::vector<std::string> want{
      "format",         "format_version",    "run",        "options", "frame",
      "fragments",      "mass_distribution", "demolition", "debris",  "failures",
      "classification", "mechanisms",        "dr_history", "energy"};
  EXPECT_EQ(keys, want);
  // Non-finite numbers are null (JSON has no NaN): SceneB has too few fragments for a fit.
  EXPECT_FALSE(j.at("mass_distribution").at("ml_fit").at("valid").get<bool>());
  EXPECT_TRUE(j.at("mass_distribution").at("ml_fit").at("alpha").is_null());
  EXPECT_EQ(json.str().find("nan"), std::string::npos);
  EXPECT_EQ(json.str().find("inf"), std::string::npos);
  WriteFragmentsCsv(r, csv);
  EXPECT_EQ(CountLines(csv.str()), 2);  // header + one fragment
  EXPECT_NE(FormatSummary(r).find("DR = 0.5"), std::string::npos);
}

TEST(AnalyzeCli, WritesReportsAndPrintsASummary) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string path = dir.File("b.h5");
  scene.Write(path);
  std::string out, err;
  const std::string json = dir.File("report.json"), csv = dir.File("fragments.csv");
  ASSERT_EQ(RunAnalyze(dir, "'" + path + "' --json '" + json + "' --csv '" + csv + "'", &out, &err),
            0)
      << err;
  EXPECT_NE(out.find("DR = 0.5"), std::string::npos) << out;
  const nlohmann::json report = nlohmann::json::parse(ReadText(json));
  EXPECT_EQ(report.at("demolition").at("lost_panels"), 2);
  EXPECT_EQ(report.at("run").at("path"), path);
  EXPECT_EQ(CountLines(ReadText(csv)), 2);
  // --drop-threshold reaches the analysis: 1.5 m no longer counts the 1 m drops.
  ASSERT_EQ(RunAnalyze(dir, "'" + path + "' --drop-threshold 1.5", &out, &err), 0) << err;
  EXPECT_NE(out.find("DR = 0.25"), std::string::npos) << out;
}

// Each bad input: exit code 2 and exactly one line on stderr, starting "rubble: error:" (or a
// usage error from the parser).
void ExpectOneLineError(const ScopedDir& dir, const std::string& args, const std::string& needle) {
  std::string out, err;
  EXPECT_EQ(RunAnalyze(dir, args, &out, &err), 2) << args << "\n" << out << err;
  EXPECT_EQ(CountLines(err), 1) << err;
  EXPECT_EQ(err.rfind("rubble: error: ", 0), 0u) << err;
  EXPECT_NE(err.find(needle), std::string::npos) << err;
}

TEST(AnalyzeCli, BadFilesGiveOneLineAndExitCode2) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string good = dir.File("good.h5");
  scene.Write(good);

  ExpectOneLineError(dir, "'" + dir.File("missing.h5") + "'", "missing.h5");

  const std::string text = dir.File("text.h5");
  std::ofstream(text) << "not an HDF5 file\n";
  ExpectOneLineError(dir, "'" + text + "'", "not an HDF5 file");

  // Truncated: the first half of a good file.
  const std::string truncated = dir.File("truncated.h5");
  {
    const std::string bytes = ReadText(good);
    std::ofstream(truncated, std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  ExpectOneLineError(dir, "'" + truncated + "'", "truncated.h5");

  // An HDF5 file written by another program.
  const std::string foreign = dir.File("foreign.h5");
  {
    const hid_t f = H5Fcreate(foreign.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    const hsize_t dims[1] = {4};
    const hid_t space = H5Screate_simple(1, dims, nullptr);
    const hid_t d =
        H5Dcreate2(f, "temperature", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    const double values[4] = {1, 2, 3, 4};
    H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values);
    H5Dclose(d);
    H5Sclose(space);
    H5Fclose(f);
  }
  ExpectOneLineError(dir, "'" + foreign + "'", "foreign.h5");

  // A run file that lacks a required dataset.
  const std::string no_mass = dir.File("no_mass.h5");
  scene.Write(no_mass);
  ASSERT_TRUE(testing::DeleteLink(no_mass, "/nodes/mass"));
  ExpectOneLineError(dir, "'" + no_mass + "'", "/nodes/mass");

  // An optional dataset of the wrong shape.
  const std::string bad_cause = dir.File("bad_cause.h5");
  scene.Write(bad_cause, /*with_extras=*/false);
  ASSERT_TRUE(testing::WriteFailureCause(bad_cause, {1, 2, 3}));
  ExpectOneLineError(dir, "'" + bad_cause + "'", "failure_cause");

  // Bad options.
  ExpectOneLineError(dir, "'" + good + "' --frame 7", "out of range");
  ExpectOneLineError(dir, "'" + good + "' --rest-speed -1", "--rest-speed");
}

// With the renderer the same command writes the plots (then the test has nothing to check).
// `--plots` writes PNG charts with the renderer, and without it (RUBBLE_WITH_RENDER=OFF) is a
// one-line error naming the option with exit 2: either way it is checked, never skipped.
TEST(AnalyzeCli, PlotsNeedTheRenderer) {
  const ScopedDir dir;
  const SceneB scene;
  const std::string good = dir.File("good.h5");
  scene.Write(good);
  std::string out, err;
  const std::string plots = dir.File("plots");
  const int code = RunAnalyze(dir, "'" + good + "' --plots '" + plots + "'", &out, &err);
  if (code == 0) {  // this rubble has the renderer: the charts are there
    int pngs = 0;
    for (const auto& f : std::filesystem::directory_iterator(plots)) {
      if (f.path().extension() == ".png" && f.file_size() > 0) ++pngs;
    }
    EXPECT_GE(pngs, 1) << "no PNG written to " << plots;
    return;
  }
  EXPECT_EQ(code, 2);
  EXPECT_EQ(CountLines(err), 1) << err;
  EXPECT_NE(err.find("--plots"), std::string::npos) << err;
}

}  // namespace
}  // namespace rubble::analysis
