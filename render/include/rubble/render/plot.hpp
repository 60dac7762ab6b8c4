// Line and scatter plots as PNG files (vtkChartXY on the headless OffscreenContext).
// Used by `rubble analyze --plots DIR`.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rubble::render {

struct PlotSeries {
  std::string label;         // legend entry ("" = none)
  std::vector<double> x, y;  // same length
  bool points = false;       // markers instead of a line
  // Error bars: half-lengths per point (empty = none; else the length of x), drawn as
  // vertical segments y -+ err in the series' colour.
  std::vector<double> y_err = {};
};

// Corner of the plot area that holds the legend.
enum class LegendCorner { kTopRight, kTopLeft, kBottomLeft, kBottomRight };

struct PlotSpec {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;  // points with a non-positive coordinate on a log axis are
                                      // left out
  std::vector<PlotSeries> series;
  // Fixed y-axis range [first, second] (e.g. a fraction on [0, 1]); automatic when absent.
  std::optional<std::pair<double, double>> y_range;
  // Labelled x ticks (value, label) in place of the automatic numbers: a categorical axis, e.g.
  // one tick per removal scenario at x = 0, 1, 2, ... Empty = automatic ticks.
  std::vector<std::pair<double, std::string>> x_ticks = {};
  int width = 900, height = 600;
  LegendCorner legend = LegendCorner::kTopRight;
};

// Renders `spec` and writes it to `path` (PNG). Throws std::runtime_error on invalid input
// (x and y of different lengths, size out of range, nothing plottable) or I/O failure.
void WritePlotPng(const PlotSpec& spec, const std::string& path);

// A plan-view heat map (vtkChartHistogram2D): non-negative values on square cells in a
// sequential colour map, white for zero, with a colour bar and polylines drawn on top.
struct HeatMapSpec {
  std::string title, x_label = "x [m]", y_label = "y [m]";
  std::string scale_label;            // the colour bar's title (the values' unit)
  double origin_x = 0, origin_y = 0;  // corner of cell (0, 0)
  double cell = 1;                    // side of the square cells
  int nx = 0, ny = 0;
  // nx * ny values, cell (i, j) at j * nx + i (rows along y from origin_y); finite, >= 0.
  std::vector<double> values;
  // Polylines in plot coordinates, drawn in black over the cells (e.g. a closed outline: the
  // first point repeated at the end).
  std::vector<std::vector<std::pair<double, double>>> lines = {};
  // The longer side of the plot area in pixels; the other follows the cells' aspect (one metre
  // is as long in x as in y), at least 120 pixels. The image adds margins for the axes, the
  // title and the colour bar: it is (plot width + 260) x (plot height + 120) pixels, the plot
  // area's lower left corner 90 pixels from the left and 70 from the bottom.
  int plot_size = 640;
};

// The colour of `value` on the scale [0, max] that WriteHeatMapPng uses (white for 0, pale
// yellow just above, through orange and red to dark red at max and beyond).
std::array<unsigned char, 3> HeatMapColor(double value, double max);

// Renders `spec` and writes it to `path` (PNG). Throws std::runtime_error on invalid input (no
// cells, values of the wrong count, negative or not finite, cell not > 0, plot_size out of
// 64..4096) or I/O failure.
void WriteHeatMapPng(const HeatMapSpec& spec, const std::string& path);

}  // namespace rubble::render
