// Text appearance shared by frames and plots (internal). VTK's built-in font draws square
// brackets like parentheses, so DejaVu Sans is used when installed (fonts-dejavu-core).
#pragma once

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

}  // namespace rubble::render::detail
