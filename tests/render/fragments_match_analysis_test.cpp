// `rubble render` draws the fragments `rubble analyze` reports (issue 14 item 4, issue 15 item 3):
// a real partial collapse through `rubble run`, frames of it analysed with `rubble analyze` and
// rendered with RenderRun; the fragment counts agree frame by frame, and the legend names the
// heaviest fragments with the analysis' masses, each swatch in the colour its fragment is drawn.
//
// The scene is examples/demo-collapse.toml (the demo of scripts/demo.sh): a 2x2x2 RC frame,
// brittle, contacts on, loses a ground-storey facade column and collapses partly (DR 0.5, ~170
// fragments at rest, ~4 s of run on 2 cores). The interior spheres of its removed column (7) are
// left out by the analysis (exclude_removed_nodes); a labelling of render's own counted each as
// one more falling fragment (issue 14: "8 fragments" reported, "15 falling fragments" drawn).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/render/image.hpp"
#include "rubble/render/run_render.hpp"

namespace rubble::render {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using rubble::test::ReadText;

class FragmentsMatchAnalysis : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    unsetenv("DISPLAY");
    dir_ = fs::temp_directory_path() / ("rubble_render_fragments_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    run_ = dir_ / "run.h5";
    std::string args = "run '";
    args += RUBBLE_SOURCE_DIR;
    args += "/examples/demo-collapse.toml' -q -o '" + run_.string() + "'";
    run_status_ = Rubble(args, "run.log");
  }
  static void TearDownTestSuite() {
    if (std::getenv("RUBBLE_KEEP_TEST_FILES") == nullptr) fs::remove_all(dir_);
  }
  static int Rubble(const std::string& args, const std::string& log) {
    std::string cmd = "'";
    cmd += RUBBLE_BINARY;
    cmd += "' ";
    cmd += args;
    cmd += " >'";
    cmd += (dir_ / log).string();
    cmd += "' 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // `rubble analyze --frame k`: the JSON report and the fragment masses of the CSV, heaviest
  // first.
  static Json Analyze(std::int64_t k, std::vector<double>& masses) {
    const std::string tag = "frame" + std::to_string(k);
    const fs::path json = dir_ / (tag + ".json"), csv = dir_ / (tag + ".csv");
    EXPECT_EQ(Rubble("analyze '" + run_.string() + "' --no-history --frame " + std::to_string(k) +
                         " --json '" + json.string() + "' --csv '" + csv.string() + "'",
                     tag + ".log"),
              0)
        << ReadText(dir_ / (tag + ".log"));
    std::istringstream lines(ReadText(csv));
    std::string line;
    std::getline(lines, line);  // fragment,component,nodes,mass,...
    masses.clear();
    while (std::getline(lines, line)) {
      std::stringstream cells(line);
      std::string cell;
      for (int c = 0; c < 4; ++c) std::getline(cells, cell, ',');
      masses.push_back(std::stod(cell));
    }
    return Json::parse(ReadText(json));
  }
  static inline fs::path dir_, run_;
  static inline int run_status_ = -1;
};

TEST_F(FragmentsMatchAnalysis, CountsMassesAndColoursOfARealPartialCollapse) {
  ASSERT_EQ(run_status_, 0) << ReadText(dir_ / "run.log");
  const RunReader reader(run_.string());
  const std::int64_t n = reader.NumFrames();
  ASSERT_GT(n, 10);
  RunRenderOptions opt;
  opt.input = run_.string();
  opt.out_dir = (dir_ / "frames").string();
  opt.frames = {n / 4, n / 2, n - 1};
  opt.width = 960;
  opt.height = 540;  // solid members (the default): shaded, so drawn colours are shades of it
  const RunRenderResult result = RenderRun(opt);
  ASSERT_EQ(result.rendered.size(), opt.frames.size());
  int with_fragments = 0;
  for (const RenderedFrame& rf : result.rendered) {
    std::vector<double> masses;
    const Json report = Analyze(rf.index, masses);
    const int count = report.at("fragments").at("count").get<int>();
    std::printf(
        "[ info     ] frame %lld (t = %.2f s): analysis %d fragments (%d nodes left out), "
        "render %d labelled, %d drawn\n",
        static_cast<long long>(rf.index), rf.time, count,
        report.at("fragments").at("excluded_nodes").get<int>(), rf.fragments, rf.drawn_fragments);
    EXPECT_EQ(rf.fragments, count) << "frame " << rf.index;
    EXPECT_EQ(rf.drawn_fragments, count) << "frame " << rf.index;
    with_fragments += count > 0 ? 1 : 0;
    if (rf.index == n - 1) {
      const double dr = report.at("demolition").at("dr").get<double>();
      EXPECT_GT(dr, 0.0) << "not a collapse";
      EXPECT_LT(dr, 1.0) << "not a partial collapse";
      EXPECT_GT(report.at("fragments").at("excluded_nodes").get<int>(), 0);
    }

    // The legend: the heaviest fragments with the analysis' masses, in their drawn colours.
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(rf.index));
    const Image im = ReadPng((fs::path(opt.out_dir) / name).string());
    std::size_t k = 0;
    for (const LegendEntry& e : rf.legend) {
      if (e.component < 0) continue;
      ASSERT_LT(k, masses.size());
      EXPECT_NEAR(e.mass, masses[k], 1e-9 * masses[k]) << e.label;
      ++k;
      // In the scene a shade of the colour (s c, s in [0.3, 1]: the spheres' and the solids'
      // shading scale it), in the legend exactly the colour.
      int in_scene = 0, in_legend = 0;
      const double c[3] = {double(e.color.r), double(e.color.g), double(e.color.b)};
      const double cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
      for (int y = 0; y < im.height; ++y) {
        for (int x = 0; x < im.width; ++x) {
          const std::uint8_t* p = im.Pixel(x, y);
          if (x >= 0.8 * im.width) {
            in_legend += p[0] == e.color.r && p[1] == e.color.g && p[2] == e.color.b;
            continue;
          }
          if (x >= 0.75 * im.width) continue;
          const double shade = (p[0] * c[0] + p[1] * c[1] + p[2] * c[2]) / cc;
          if (shade < 0.3 || shade > 1.02) continue;
          bool near = true;
          for (int ch = 0; ch < 3; ++ch) near = near && std::abs(p[ch] - shade * c[ch]) <= 3;
          in_scene += near;
        }
      }
      EXPECT_GT(in_scene, 0) << "frame " << rf.index << ": " << e.label << " is not drawn";
      EXPECT_GT(in_legend, 20) << "frame " << rf.index << ": " << e.label << " has no swatch";
    }
    EXPECT_EQ(k, std::min<std::size_t>(masses.size(), 5)) << "frame " << rf.index;
  }
  EXPECT_GT(with_fragments, 0);
}

}  // namespace
}  // namespace rubble::render
