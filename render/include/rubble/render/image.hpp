// An 8-bit RGB image in memory, top row first, and PNG output.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace rubble::render {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3 bytes, row 0 is the top row

  const std::uint8_t* Pixel(int x, int y) const { return rgb.data() + 3 * (y * width + x); }
};

// Writes `image` as an RGB PNG (zlib level `compression`, 0..9). Throws std::runtime_error.
void WritePng(const Image& image, const std::string& path, int compression = 1);
// Reads an 8-bit PNG (grey, RGB or RGBA; alpha dropped) into an RGB image. Throws
// std::runtime_error.
Image ReadPng(const std::string& path);

}  // namespace rubble::render
