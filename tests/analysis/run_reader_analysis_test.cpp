// The analysis reads run files only through rubble::RunReader: its report on scene B is the
// one recorded before (golden/scene_b_report.json, written by the analysis of commit ac62235,
// which read /elements/failure_cause and the positions with the HDF5 C API itself, with the keys
// added since: every value it had is unchanged), whether the failure causes were added to the
// file afterwards or written by the engine with the plastic law's damage and plastic series.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "analysis/scenes.hpp"
#include "rubble/analysis/report.hpp"

namespace rubble::analysis {
namespace {

using rubble::test::ScopedDir;
using testing::SceneB;

// Scene B as a run of the plastic law: RunWriter writes the failure causes (final ones at every
// frame), damage and plastic itself.
void WritePlasticRun(const SceneB& scene, const std::string& path) {
  RunStatic run = scene.run;
  run.has_plasticity = true;
  RunWriter w(path, run);
  for (int k = 0; k < 3; ++k) {
    Frame f = scene.At(k);
    f.failure_cause = scene.cause;
    f.damage.assign(run.NumElements(), 0.1 * k);
    f.plastic.assign(run.NumElements(), 0.01 * k);
    w.Append(f);
  }
  w.SetAttribute("removal_time", SceneB::kRemoval);
  w.SetAttribute("service_status", "intact");
  w.SetAttribute("end_phase", "rest");
  w.Close("completed");
}

// The report as JSON, without the file's path.
nlohmann::json Report(const std::string& path) {
  std::ostringstream out;
  WriteReportJson(AnalyzeRun(path), out);
  nlohmann::json report = nlohmann::json::parse(out.str());
  report["run"].erase("path");
  return report;
}

TEST(AnalysisThroughRunReader, SceneBReportAsRecordedBefore) {
  std::ifstream in(std::string(RUBBLE_SOURCE_DIR) + "/tests/analysis/golden/scene_b_report.json");
  ASSERT_TRUE(in) << "golden/scene_b_report.json missing";
  const nlohmann::json golden = nlohmann::json::parse(in);
  const ScopedDir dir;
  const SceneB scene;
  const std::string added = dir.File("added.h5"), plastic = dir.File("plastic.h5");
  scene.Write(added);
  WritePlasticRun(scene, plastic);
  EXPECT_EQ(Report(added), golden) << Report(added).dump(1);
  EXPECT_EQ(Report(plastic), golden) << Report(plastic).dump(1);
}

}  // namespace
}  // namespace rubble::analysis
