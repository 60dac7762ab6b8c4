// WritePlotPng: size, content, log axes, errors.
#include "rubble/render/plot.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "rubble/render/image.hpp"

namespace rubble::render {
namespace {

namespace fs = std::filesystem;

class PlotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");
    dir_ = fs::temp_directory_path() / ("rubble_plot_test_" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// Pixels that are clearly the first series colour (blue, 31 90 170).
int BluePixels(const Image& im) {
  int n = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      const std::uint8_t* p = im.Pixel(x, y);
      n += (p[2] > 140 && p[0] < 90 && p[1] < 130) ? 1 : 0;
    }
  }
  return n;
}

PlotSpec Decay(bool log_y) {
  PlotSpec spec;
  spec.title = "decay";
  spec.x_label = "t [s]";
  spec.y_label = "E [J]";
  spec.log_y = log_y;
  spec.width = 400;
  spec.height = 300;
  PlotSeries s{"E", {}, {}, false};
  for (int i = 0; i <= 100; ++i) {
    s.x.push_back(0.01 * i);
    s.y.push_back(std::exp(-5.0 * 0.01 * i));
  }
  spec.series.push_back(s);
  spec.series.push_back({"points", {0.2, 0.5, 0.8}, {0.5, 0.1, 0.02}, true});
  return spec;
}

TEST_F(PlotTest, WritesPngOfRequestedSizeWithTheCurve) {
  WritePlotPng(Decay(false), Path("lin.png"));
  const Image im = ReadPng(Path("lin.png"));
  EXPECT_EQ(im.width, 400);
  EXPECT_EQ(im.height, 300);
  EXPECT_GT(BluePixels(im), 150);  // a 2 px line across most of the plot
}

TEST_F(PlotTest, LogAxesDropNonPositivePoints) {
  PlotSpec spec = Decay(true);
  spec.log_x = true;  // x = 0 is left out
  spec.series[0].y[50] = -1.0;
  WritePlotPng(spec, Path("log.png"));
  const Image im = ReadPng(Path("log.png"));
  EXPECT_GT(BluePixels(im), 100);
  // On a log y axis exp(-5t) is a straight line: compare with the linear plot, where it bends;
  // both must differ.
  WritePlotPng(Decay(false), Path("lin.png"));
  EXPECT_FALSE(ReadPng(Path("lin.png")).rgb == im.rgb);
}

TEST_F(PlotTest, RejectsBadInput) {
  PlotSpec spec = Decay(false);
  spec.series[0].y.pop_back();
  EXPECT_THROW(WritePlotPng(spec, Path("bad.png")), std::runtime_error);
  PlotSpec empty;
  EXPECT_THROW(WritePlotPng(empty, Path("empty.png")), std::runtime_error);
  PlotSpec negative = Decay(true);
  for (auto& s : negative.series) {
    for (double& y : s.y) y = -y;
  }
  EXPECT_THROW(WritePlotPng(negative, Path("neg.png")), std::runtime_error);
  PlotSpec tiny = Decay(false);
  tiny.width = 4;
  EXPECT_THROW(WritePlotPng(tiny, Path("tiny.png")), std::runtime_error);
  EXPECT_THROW(WritePlotPng(Decay(false), Path("no/such/dir/x.png")), std::runtime_error);
}

// A categorical x axis: labelled ticks replace the numbers (the plot differs from the same one
// with automatic ticks, and its markers are drawn); a tick at a non-finite x is refused.
TEST_F(PlotTest, LabelledTicksMakeACategoricalAxis) {
  PlotSpec spec;
  spec.title = "scenarios";
  spec.y_label = "DR";
  spec.width = 400;
  spec.height = 300;
  spec.series.push_back({"DR", {0, 1, 2, 3}, {0.14, 0.16, 0.5, 0.9}, true, {0, 0.02, 0.05, 0}});
  WritePlotPng(spec, Path("auto.png"));
  spec.x_ticks = {{0, "corner"}, {1, "long side"}, {2, "short side"}, {3, "interior"}};
  WritePlotPng(spec, Path("ticks.png"));
  const Image im = ReadPng(Path("ticks.png"));
  EXPECT_GT(BluePixels(im), 20);
  EXPECT_FALSE(ReadPng(Path("auto.png")).rgb == im.rgb);
  spec.x_ticks.push_back({NAN, "nowhere"});
  EXPECT_THROW(WritePlotPng(spec, Path("bad.png")), std::runtime_error);
}

TEST_F(PlotTest, SeveralPlotsInOneProcess) {
  const std::string names[] = {"p0.png", "p1.png", "p2.png"};
  for (int i = 0; i < 3; ++i) WritePlotPng(Decay(i % 2 == 1), Path(names[i]));
  for (const std::string& name : names) EXPECT_TRUE(fs::exists(Path(name))) << name;
}

}  // namespace
}  // namespace rubble::render
