// WriteHeatMapPng: size, the cells' colours where they are, the outline, errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "rubble/render/image.hpp"
#include "rubble/render/plot.hpp"

namespace rubble::render {
namespace {

namespace fs = std::filesystem;

class HeatMapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");
    dir_ = fs::temp_directory_path() / ("rubble_heat_map_test_" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// 4 x 2 cells of 1 m from (0, 0): 10 at cell (3, 1) (the maximum), 5 at (0, 0), else empty;
// the outline [1, 3] x [0, 2] on top. Plot area 400 x 200 pixels.
HeatMapSpec TwoCells() {
  HeatMapSpec spec;
  spec.title = "two cells";
  spec.scale_label = "kg/m^2";
  spec.nx = 4;
  spec.ny = 2;
  spec.cell = 1;
  spec.values.assign(8, 0.0);
  spec.values[1 * 4 + 3] = 10;
  spec.values[0] = 5;
  spec.lines.push_back({{1, 0}, {3, 0}, {3, 2}, {1, 2}, {1, 0}});
  spec.plot_size = 400;
  return spec;
}

// The image pixel of plot point (x, y) for TwoCells' layout (plot area from (90, 70) pixels,
// 100 pixels per metre, row 0 at the top of the 320 rows).
const std::uint8_t* At(const Image& im, double x, double y) {
  const int px = 90 + static_cast<int>(x * 100), py = 70 + static_cast<int>(y * 100);
  return im.Pixel(px, im.height - 1 - py);
}

void ExpectColor(const std::uint8_t* p, std::array<unsigned char, 3> want, const char* what) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(p[c], want[c], 12) << what << " channel " << c;
  }
}

TEST(HeatMapColor, WhiteForZeroThenTheSequentialScale) {
  EXPECT_EQ(HeatMapColor(0, 10), (std::array<unsigned char, 3>{255, 255, 255}));
  EXPECT_EQ(HeatMapColor(1e-3, 10), (std::array<unsigned char, 3>{255, 255, 204}));
  EXPECT_EQ(HeatMapColor(5, 10), (std::array<unsigned char, 3>{253, 141, 60}));
  EXPECT_EQ(HeatMapColor(10, 10), (std::array<unsigned char, 3>{128, 0, 38}));
  EXPECT_EQ(HeatMapColor(20, 10), (std::array<unsigned char, 3>{128, 0, 38}));  // clamped
  EXPECT_EQ(HeatMapColor(3, 0), (std::array<unsigned char, 3>{255, 255, 255}));
}

TEST_F(HeatMapTest, CellsAreDrawnWhereTheyAreWithTheOutline) {
  const std::string path = Path("map.png");
  WriteHeatMapPng(TwoCells(), path);
  const Image im = ReadPng(path);
  ASSERT_EQ(im.width, 400 + 260);
  ASSERT_EQ(im.height, 200 + 120);
  ExpectColor(At(im, 3.5, 1.5), HeatMapColor(10, 10), "cell (3, 1)");
  ExpectColor(At(im, 0.5, 0.5), HeatMapColor(5, 10), "cell (0, 0)");
  ExpectColor(At(im, 2.0, 1.5), {255, 255, 255}, "empty cell (2, 1)");
  ExpectColor(At(im, 0.5, 1.5), {255, 255, 255}, "empty cell (0, 1)");
  // The outline's left edge at x = 1 m: a dark pixel within two of it.
  int darkest = 255 * 3;
  for (int dx = -2; dx <= 2; ++dx) {
    const std::uint8_t* p = im.Pixel(90 + 100 + dx, im.height - 1 - (70 + 100));
    darkest = std::min(darkest, p[0] + p[1] + p[2]);
  }
  EXPECT_LT(darkest, 150);
  // The colour bar right of the plot area holds the scale's dark red.
  int bar = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 90 + 400; x < im.width; ++x) {
      const std::uint8_t* p = im.Pixel(x, y);
      bar += (p[0] > 100 && p[0] < 160 && p[1] < 30 && p[2] < 70) ? 1 : 0;
    }
  }
  EXPECT_GT(bar, 20);
}

TEST_F(HeatMapTest, TallGridsKeepTheAspectAndEmptyGridsAreWhite) {
  HeatMapSpec spec;
  spec.nx = 1;
  spec.ny = 4;
  spec.cell = 0.5;
  spec.values.assign(4, 0.0);
  spec.plot_size = 300;
  const std::string path = Path("tall.png");
  WriteHeatMapPng(spec, path);
  const Image im = ReadPng(path);
  EXPECT_EQ(im.width, 120 + 260);  // 300 / 4 = 75 pixels, raised to the minimum 120
  EXPECT_EQ(im.height, 300 + 120);
  const std::uint8_t* p = im.Pixel(90 + 60, im.height - 1 - (70 + 150));
  EXPECT_EQ(p[0] + p[1] + p[2], 3 * 255);
}

TEST_F(HeatMapTest, BadInputThrows) {
  HeatMapSpec spec = TwoCells();
  spec.values.pop_back();
  EXPECT_THROW(WriteHeatMapPng(spec, Path("a.png")), std::runtime_error);
  spec = TwoCells();
  spec.values[2] = -1;
  EXPECT_THROW(WriteHeatMapPng(spec, Path("b.png")), std::runtime_error);
  spec = TwoCells();
  spec.cell = 0;
  EXPECT_THROW(WriteHeatMapPng(spec, Path("c.png")), std::runtime_error);
  spec = TwoCells();
  spec.nx = 0;
  EXPECT_THROW(WriteHeatMapPng(spec, Path("d.png")), std::runtime_error);
  EXPECT_FALSE(fs::exists(Path("a.png")));
}

}  // namespace
}  // namespace rubble::render
