// WritePlotPng: vtkChartXY in a vtkContextActor on the OffscreenContext (no vtkContextView, whose
// interactor set-up is not needed headless).
#include "rubble/render/plot.hpp"

#include <vtkAxis.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContextActor.h>
#include <vtkContextScene.h>
#include <vtkDoubleArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkNew.h>
#include <vtkPlot.h>
#include <vtkPlotPoints.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "rubble/render/offscreen.hpp"
#include "text_style.hpp"

namespace rubble::render {

namespace {

// Series colours (RGB), cycled: twelve that stay apart on white, so the ten components of the
// energy budget get ten different colours.
constexpr std::array<std::array<unsigned char, 3>, 12> kSeriesColors = {{{31, 90, 170},
                                                                         {214, 96, 20},
                                                                         {40, 150, 60},
                                                                         {190, 30, 45},
                                                                         {120, 80, 170},
                                                                         {130, 85, 60},
                                                                         {210, 90, 170},
                                                                         {90, 90, 90},
                                                                         {175, 165, 20},
                                                                         {20, 170, 190},
                                                                         {0, 0, 0},
                                                                         {250, 170, 60}}};

bool Plottable(double v, bool log) { return std::isfinite(v) && (!log || v > 0); }

}  // namespace

void WritePlotPng(const PlotSpec& spec, const std::string& path) {
  if (spec.width < 16 || spec.height < 16 || spec.width > 8192 || spec.height > 8192) {
    throw std::runtime_error("plot " + path + ": size " + std::to_string(spec.width) + "x" +
                             std::to_string(spec.height) + " out of range 16..8192");
  }
  OffscreenContext context(spec.width, spec.height);
  vtkNew<vtkRenderer> renderer;
  renderer->SetBackground(1, 1, 1);
  context.Window()->AddRenderer(renderer);

  vtkNew<vtkChartXY> chart;
  vtkNew<vtkContextScene> scene;
  vtkNew<vtkContextActor> actor;
  scene->AddItem(chart);
  actor->SetScene(scene);
  renderer->AddActor(actor);
  scene->SetRenderer(renderer);

  const auto [x_axis, y_axis] = detail::StyleChart(chart, spec.title, spec.x_label, spec.y_label);
  x_axis->SetLogScale(spec.log_x);
  y_axis->SetLogScale(spec.log_y);
  if (!spec.x_ticks.empty()) {
    vtkNew<vtkDoubleArray> positions;
    vtkNew<vtkStringArray> labels;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& [x, label] : spec.x_ticks) {
      if (!std::isfinite(x)) {
        throw std::runtime_error("plot " + path + ": x tick '" + label + "' at a non-finite x");
      }
      positions->InsertNextValue(x);
      labels->InsertNextValue(label);
      lo = std::min(lo, x), hi = std::max(hi, x);
    }
    x_axis->SetCustomTickPositions(positions, labels);
    // Half a tick's spacing of margin, so that the first and last markers are not on the frame.
    const double margin =
        spec.x_ticks.size() > 1 ? 0.5 * (hi - lo) / (spec.x_ticks.size() - 1) : 0.5;
    x_axis->SetBehavior(vtkAxis::FIXED);
    x_axis->SetRange(lo - margin, hi + margin);
  }
  if (spec.y_range) {
    y_axis->SetBehavior(vtkAxis::FIXED);
    y_axis->SetRange(spec.y_range->first, spec.y_range->second);
  }

  std::vector<vtkSmartPointer<vtkTable>> tables;
  bool any_label = false;
  std::size_t plotted = 0;
  for (std::size_t i = 0; i < spec.series.size(); ++i) {
    const PlotSeries& s = spec.series[i];
    if (s.x.size() != s.y.size()) {
      throw std::runtime_error("plot " + path + ": series '" + s.label + "' has " +
                               std::to_string(s.x.size()) + " x values but " +
                               std::to_string(s.y.size()) + " y values");
    }
    if (!s.y_err.empty() && s.y_err.size() != s.x.size()) {
      throw std::runtime_error("plot " + path + ": series '" + s.label + "' has " +
                               std::to_string(s.x.size()) + " points but " +
                               std::to_string(s.y_err.size()) + " error bars");
    }
    vtkNew<vtkDoubleArray> xs, ys;
    xs->SetName("x");
    std::string column = s.label;
    if (column.empty()) column = std::string("y").append(std::to_string(i));
    ys->SetName(column.c_str());
    for (std::size_t k = 0; k < s.x.size(); ++k) {
      if (Plottable(s.x[k], spec.log_x) && Plottable(s.y[k], spec.log_y)) {
        xs->InsertNextValue(s.x[k]);
        ys->InsertNextValue(s.y[k]);
      }
    }
    if (xs->GetNumberOfTuples() == 0) continue;
    auto table = vtkSmartPointer<vtkTable>::New();
    table->AddColumn(xs);
    table->AddColumn(ys);
    tables.push_back(table);
    vtkPlot* plot = chart->AddPlot(s.points ? vtkChart::POINTS : vtkChart::LINE);
    plot->SetInputData(table, 0, 1);
    const auto& c = kSeriesColors[i % kSeriesColors.size()];
    plot->SetColor(c[0], c[1], c[2], 255);
    plot->SetWidth(s.points ? 1.0f : 2.0f);
    if (auto* points = vtkPlotPoints::SafeDownCast(plot); points != nullptr && s.points) {
      points->SetMarkerStyle(vtkPlotPoints::CIRCLE);
      points->SetMarkerSize(6);
    }
    plot->SetLabel(s.label);
    plot->SetLegendVisibility(!s.label.empty());
    any_label = any_label || !s.label.empty();
    ++plotted;
    for (std::size_t k = 0; k < s.y_err.size(); ++k) {
      const double lo = s.y[k] - s.y_err[k], hi = s.y[k] + s.y_err[k];
      if (!(s.y_err[k] > 0) || !Plottable(s.x[k], spec.log_x) || !Plottable(lo, spec.log_y) ||
          !Plottable(hi, spec.log_y)) {
        continue;
      }
      const unsigned char rgb[3] = {c[0], c[1], c[2]};
      detail::AddPolyline(chart, tables, {{s.x[k], lo}, {s.x[k], hi}},
                          column + " error " + std::to_string(k), rgb, 1.5f);
    }
  }
  if (plotted == 0) {
    throw std::runtime_error("plot " + path + ": no plottable data" +
                             std::string(spec.log_x || spec.log_y ? " (log axes need > 0)" : ""));
  }
  chart->SetShowLegend(any_label);
  if (any_label) {
    vtkChartLegend* legend = chart->GetLegend();
    detail::StyleText(legend->GetLabelProperties(), 13);
    const bool left =
        spec.legend == LegendCorner::kTopLeft || spec.legend == LegendCorner::kBottomLeft;
    const bool top =
        spec.legend == LegendCorner::kTopLeft || spec.legend == LegendCorner::kTopRight;
    legend->SetHorizontalAlignment(left ? vtkChartLegend::LEFT : vtkChartLegend::RIGHT);
    legend->SetVerticalAlignment(top ? vtkChartLegend::TOP : vtkChartLegend::BOTTOM);
  }

  // The first render settles the axes (log scale becomes active only once the axis range is
  // known); plots cache their transformed points, so render a second time.
  Image image;
  context.RenderTo(image);
  chart->RecalculateBounds();
  context.RenderTo(image);
  WritePng(image, path);
}

}  // namespace rubble::render
