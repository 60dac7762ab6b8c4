// Line and scatter plots as PNG files (vtkChartXY on the headless OffscreenContext).
// Used by `rubble analyze --plots DIR`.
#pragma once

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

}  // namespace rubble::render
