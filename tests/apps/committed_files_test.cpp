// Run files written by an earlier rubble still read, analyse, render and resume (issue 37): the
// run files under tests/data/ were written once, at run-file format 1, and are never rewritten
// (tests/data/README.md). A change that breaks one of them breaks the users' files of that
// format too; a new format adds its own files beside them.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "common/test_process.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using test::ReadText;
using test::RunRubble;
using test::ScopedDir;

const fs::path kData = fs::path(RUBBLE_SOURCE_DIR) / "tests" / "data";

// The complete run: the fixture scene to t = 1 s, 12 frames, 58 elements failed.
const fs::path kComplete = kData / "run-format1-complete.h5";
// The same run stopped by SIGTERM after its 8th frame, with a checkpoint at that frame.
const fs::path kStopped = kData / "run-format1-stopped.h5";
const fs::path kScene = kData / "small-collapse.toml";

TEST(CommittedRunFiles, AreOfFormatOne) {
  for (const fs::path& p : {kComplete, kStopped}) {
    const RunReader reader(p.string());
    EXPECT_EQ(reader.NumberAttribute("format_version"), 1) << p;
  }
}

TEST(CommittedRunFiles, CompleteRunReads) {
  const RunReader reader(kComplete.string());
  EXPECT_EQ(reader.Status(), RunStatus::kCompleted);
  EXPECT_EQ(reader.NumFrames(), 12);
  EXPECT_EQ(reader.NumberAttribute("failed_elements"), 58);
  EXPECT_EQ(reader.Static().mass.size(), 143u);
  EXPECT_EQ(reader.Static().rest_length.size(), 222u);
  std::vector<Vec3> x;
  reader.ReadPositions(11, x);
  EXPECT_EQ(x.size(), 143u);

  const ScopedDir dir;
  const auto e = RunRubble({"info", kComplete.string()}, dir.path);
  ASSERT_EQ(e.code, 0) << e.err;
}

TEST(CommittedRunFiles, CompleteRunAnalyses) {
  const ScopedDir dir;
  const fs::path json = dir.path / "report.json";
  const auto e = RunRubble({"analyze", kComplete.string(), "--json", json.string()}, dir.path);
  ASSERT_EQ(e.code, 0) << e.err;
  const Json report = Json::parse(ReadText(json));
  EXPECT_EQ(report["frame"]["index"], 11);
  // The analysis counts the failures the engine recorded.
  EXPECT_EQ(report["failures"]["failed"], 58);
  EXPECT_GE(report["fragments"]["count"].get<int>(), 1);
}

TEST(CommittedRunFiles, CompleteRunRenders) {
  const ScopedDir dir;
  const fs::path frames = dir.path / "frames";
  const auto e = RunRubble({"render", kComplete.string(), "-q", "-o", frames.string(), "--frames",
                            "-1", "--size", "160x120"},
                           dir.path);
  if (e.code != 0 && e.err.find("built without the renderer") != std::string::npos) {
    GTEST_SKIP() << "built without the renderer";
  }
  ASSERT_EQ(e.code, 0) << e.err;
  const std::string png = ReadText(frames / "frame_000011.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

// The stopped run continues from its checkpoint to the end; the frames it had are kept as
// they were.
TEST(CommittedRunFiles, StoppedRunResumesToTheEnd) {
  const ScopedDir dir;
  const fs::path run = dir.path / "run.h5";
  fs::copy_file(kStopped, run);
  {
    const RunReader before(run.string());
    ASSERT_EQ(before.Status(), RunStatus::kInterrupted);
    ASSERT_EQ(before.NumFrames(), 8);
    ASSERT_TRUE(before.ReadCheckpoint().has_value());
  }
  const auto e = RunRubble(
      {"run", kScene.string(), "-q", "-o", run.string(), "--threads", "1", "--resume"}, dir.path);
  ASSERT_EQ(e.code, 0) << e.err;

  const RunReader stopped(kStopped.string()), resumed(run.string());
  EXPECT_EQ(resumed.Status(), RunStatus::kCompleted);
  ASSERT_EQ(resumed.NumFrames(), 12);
  const std::vector<double> t0 = stopped.Times(), t1 = resumed.Times();
  std::vector<Vec3> x0, x1;
  for (std::int64_t k = 0; k < 8; ++k) {
    EXPECT_EQ(t0[k], t1[k]) << "frame " << k;
    stopped.ReadPositions(k, x0);
    resumed.ReadPositions(k, x1);
    ASSERT_EQ(x0.size(), x1.size());
    for (std::size_t i = 0; i < x0.size(); ++i) {
      ASSERT_EQ(x0[i], x1[i]) << "frame " << k << ", node " << i;
    }
  }
  EXPECT_GT(t1[11], 0.99);

  const fs::path json = dir.path / "report.json";
  const auto a = RunRubble({"analyze", run.string(), "--json", json.string()}, dir.path);
  ASSERT_EQ(a.code, 0) << a.err;
  EXPECT_EQ(Json::parse(ReadText(json))["frame"]["index"], 11);
}

}  // namespace
}  // namespace rubble
