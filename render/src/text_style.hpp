// Text appearance shared by frames, plots and heat maps (internal). VTK's built-in font draws
// square brackets like parentheses, so DejaVu Sans is used when installed (fonts-dejavu-core).
#pragma once

#include <vtkAxis.h>
#include <vtkChartXY.h>
#include <vtkTextProperty.h>

#include <filesystem>
#include <string>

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

}  // namespace rubble::render::detail
