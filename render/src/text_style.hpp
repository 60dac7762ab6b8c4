// Text appearance shared by frames, plots and heat maps (internal). VTK's built-in font draws
// square brackets like parentheses, so DejaVu Sans is used when installed (fonts-dejavu-core).
#pragma once

#include <vtkAxis.h>
#include <vtkChartXY.h>
#include <vtkDoubleArray.h>
#include <vtkNew.h>
#include <vtkPlot.h>
#include <vtkSmartPointer.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace rubble::render::detail {

inline const std::string& FontFile(bool bold) {
  static const std::string regular = [] {
    const char* p = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
    return std::filesystem::exists(p) ? std::string(p) : std::string();
  }();
  static const std::string heavy = [] {
    const char* p = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf";
    return std::filesystem::exists(p) ? std::string(p) : std::string();
  }();
  return bold && !heavy.empty() ? heavy : regular;
}

inline void StyleText(vtkTextProperty* tp, int size, bool bold = false) {
  tp->SetFontSize(size);
  tp->SetColor(0.1, 0.1, 0.12);
  tp->ShadowOff();
  tp->ItalicOff();
  tp->SetBold(bold);
  const std::string& file = FontFile(bold);
  if (!file.empty()) {
    tp->SetFontFamily(VTK_FONT_FILE);
    tp->SetFontFile(file.c_str());
  }
}

// A chart's title and its bottom and left axes' titles in the shared style; the two axes.
struct ChartAxes {
  vtkAxis* x;
  vtkAxis* y;
};
inline ChartAxes StyleChart(vtkChartXY* chart, const std::string& title, const std::string& x_label,
                            const std::string& y_label) {
  chart->SetTitle(title);
  StyleText(chart->GetTitleProperties(), 18, true);
  ChartAxes axes{chart->GetAxis(vtkAxis::BOTTOM), chart->GetAxis(vtkAxis::LEFT)};
  axes.x->SetTitle(x_label);
  axes.y->SetTitle(y_label);
  for (vtkAxis* axis : {axes.x, axes.y}) {
    StyleText(axis->GetTitleProperties(), 15, true);
    StyleText(axis->GetLabelProperties(), 13);
  }
  return axes;
}

// A polyline through `points` in colour `rgb` without a legend entry (error bars, outlines):
// its table goes to `tables`, which must outlive the rendering.
inline void AddPolyline(vtkChartXY* chart, std::vector<vtkSmartPointer<vtkTable>>& tables,
                        const std::vector<std::pair<double, double>>& points,
                        const std::string& name, const unsigned char (&rgb)[3], float width) {
  vtkNew<vtkDoubleArray> xs, ys;
  xs->SetName("x");
  ys->SetName(name.c_str());
  for (const auto& [x, y] : points) {
    xs->InsertNextValue(x);
    ys->InsertNextValue(y);
  }
  auto table = vtkSmartPointer<vtkTable>::New();
  table->AddColumn(xs);
  table->AddColumn(ys);
  tables.push_back(table);
  vtkPlot* line = chart->AddPlot(vtkChart::LINE);
  line->SetInputData(table, 0, 1);
  line->SetColor(rgb[0], rgb[1], rgb[2], 255);
  line->SetWidth(width);
  line->SetLegendVisibility(false);
}

}  // namespace rubble::render::detail
