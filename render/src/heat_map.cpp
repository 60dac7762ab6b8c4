// WriteHeatMapPng: vtkChartHistogram2D (the cells as an image, a vtkColorLegend colour bar)
// with line plots on top, laid out with the axes on a fixed rectangle so that x and y have the
// same scale; rendered on the OffscreenContext like WritePlotPng.
#include <vtkAxis.h>
#include <vtkChartHistogram2D.h>
#include <vtkColorLegend.h>
#include <vtkColorTransferFunction.h>
#include <vtkContextActor.h>
#include <vtkContextScene.h>
#include <vtkDoubleArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPlot.h>
#include <vtkRect.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "rubble/render/offscreen.hpp"
#include "rubble/render/plot.hpp"
#include "text_style.hpp"

namespace rubble::render {

namespace {

// The sequential scale above zero (ColorBrewer's YlOrRd): (fraction of max, RGB).
struct Stop {
  double at;
  std::array<unsigned char, 3> rgb;
};
constexpr std::array<Stop, 5> kStops{{{0.0, {255, 255, 204}},
                                      {0.25, {254, 217, 118}},
                                      {0.5, {253, 141, 60}},
                                      {0.75, {227, 26, 28}},
                                      {1.0, {128, 0, 38}}}};
// Values up to this fraction of max above zero ramp from white to the first stop.
constexpr double kWhiteRamp = 1e-6;

// Margins around the plot area [pixels]: axes and their titles left and below, the title
// above, the colour bar and its labels on the right.
constexpr int kLeft = 90, kBottom = 70, kTop = 50, kRight = 170;

}  // namespace

std::array<unsigned char, 3> HeatMapColor(double value, double max) {
  if (!(value > 0) || !(max > 0)) return {255, 255, 255};
  const double f = std::min(value / max, 1.0);
  for (std::size_t k = 1; k < kStops.size(); ++k) {
    if (f > kStops[k].at) continue;
    const double t = (f - kStops[k - 1].at) / (kStops[k].at - kStops[k - 1].at);
    std::array<unsigned char, 3> c{};
    for (int ch = 0; ch < 3; ++ch) {
      const double a = kStops[k - 1].rgb[ch], b = kStops[k].rgb[ch];
      c[ch] = static_cast<unsigned char>(std::lround(a + t * (b - a)));
    }
    return c;
  }
  return kStops.back().rgb;
}

void WriteHeatMapPng(const HeatMapSpec& spec, const std::string& path) {
  const auto fail = [&](const std::string& what) {
    throw std::runtime_error("heat map " + path + ": " + what);
  };
  if (spec.nx < 1 || spec.ny < 1) fail("no cells");
  if (spec.values.size() != static_cast<std::size_t>(spec.nx) * static_cast<std::size_t>(spec.ny))
    fail(std::to_string(spec.values.size()) + " values for " + std::to_string(spec.nx) + " x " +
         std::to_string(spec.ny) + " cells");
  if (!(std::isfinite(spec.cell) && spec.cell > 0)) fail("cell size not > 0");
  if (!std::isfinite(spec.origin_x) || !std::isfinite(spec.origin_y)) fail("origin not finite");
  if (spec.plot_size < 64 || spec.plot_size > 4096) fail("plot size out of range 64..4096");
  double max = 0;
  for (const double v : spec.values) {
    if (!(std::isfinite(v) && v >= 0)) fail("a value is negative or not finite");
    max = std::max(max, v);
  }
  const double scale_max = max > 0 ? max : 1.0;

  // The plot area keeps the cells square; the longer side is plot_size pixels.
  const double ex = spec.nx * spec.cell, ey = spec.ny * spec.cell;
  int pw = spec.plot_size, ph = spec.plot_size;
  if (ex >= ey) {
    ph = std::max(120, static_cast<int>(std::lround(spec.plot_size * ey / ex)));
  } else {
    pw = std::max(120, static_cast<int>(std::lround(spec.plot_size * ex / ey)));
  }
  const int width = pw + kLeft + kRight, height = ph + kBottom + kTop;

  OffscreenContext context(width, height);
  vtkNew<vtkRenderer> renderer;
  renderer->SetBackground(1, 1, 1);
  context.Window()->AddRenderer(renderer);
  vtkNew<vtkChartHistogram2D> chart;
  vtkNew<vtkContextScene> scene;
  vtkNew<vtkContextActor> actor;
  scene->AddItem(chart);
  actor->SetScene(scene);
  renderer->AddActor(actor);
  scene->SetRenderer(renderer);
  chart->SetLayoutStrategy(vtkChart::AXES_TO_RECT);
  chart->SetSize(vtkRectf(kLeft, kBottom, pw, ph));

  // The cells: image points are drawn as the lower left corners of cells of the spacing.
  vtkNew<vtkImageData> cells;
  cells->SetExtent(0, spec.nx - 1, 0, spec.ny - 1, 0, 0);
  cells->SetOrigin(spec.origin_x, spec.origin_y, 0);
  cells->SetSpacing(spec.cell, spec.cell, 1);
  cells->AllocateScalars(VTK_DOUBLE, 1);
  auto* data = static_cast<double*>(cells->GetScalarPointer());
  std::copy(spec.values.begin(), spec.values.end(), data);
  chart->SetInputData(cells);
  vtkNew<vtkColorTransferFunction> colors;
  colors->SetColorSpaceToRGB();
  colors->AddRGBPoint(0, 1, 1, 1);
  for (const Stop& s : kStops) {
    const double at = std::max(s.at, kWhiteRamp) * scale_max;
    colors->AddRGBPoint(at, s.rgb[0] / 255.0, s.rgb[1] / 255.0, s.rgb[2] / 255.0);
  }
  colors->ClampingOn();
  chart->SetTransferFunction(colors);
  if (auto* legend = vtkColorLegend::SafeDownCast(chart->GetLegend())) {
    legend->SetTitle(spec.scale_label);
    legend->DrawBorderOn();
    detail::StyleText(legend->GetLabelProperties(), 13);
  }
  chart->SetShowLegend(true);

  std::vector<vtkSmartPointer<vtkTable>> tables;
  for (std::size_t k = 0; k < spec.lines.size(); ++k) {
    if (spec.lines[k].size() < 2) continue;
    for (const auto& [x, y] : spec.lines[k]) {
      if (!std::isfinite(x) || !std::isfinite(y)) fail("a line point is not finite");
    }
    constexpr unsigned char kBlack[3] = {0, 0, 0};
    detail::AddPolyline(chart, tables, spec.lines[k], "line " + std::to_string(k), kBlack, 2.0f);
  }

  const auto [x_axis, y_axis] = detail::StyleChart(chart, spec.title, spec.x_label, spec.y_label);
  x_axis->SetBehavior(vtkAxis::FIXED);
  y_axis->SetBehavior(vtkAxis::FIXED);
  x_axis->SetRange(spec.origin_x, spec.origin_x + ex);
  y_axis->SetRange(spec.origin_y, spec.origin_y + ey);
  for (vtkAxis* axis : {x_axis, y_axis}) axis->SetGridVisible(false);

  Image image;
  context.RenderTo(image);
  context.RenderTo(image);
  WritePng(image, path);
}

}  // namespace rubble::render
