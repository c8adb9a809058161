#pragma once
// A small RGB raster with line drawing, written as PNG (zlib deflate, filter 0, CRC-checked
// chunks) so standard viewers open it.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace duet::gen {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

class Raster {
 public:
  Raster(int width, int height, Rgb background);
  int width() const { return width_; }
  int height() const { return height_; }
  void Set(int x, int y, Rgb c);
  Rgb Get(int x, int y) const;
  // A line `thickness` pixels wide (clipped to the raster).
  void Line(double x0, double y0, double x1, double y1, Rgb c, int thickness = 1);
  void Fill(int x0, int y0, int x1, int y1, Rgb c);
  // `text` in a 5x7 pixel font (capitals, digits, `:;.-/()` and space; lower case drawn as
  // capitals, anything else as a space), its top-left corner at (x, y), each font pixel `scale`
  // pixels square. Returns the x after the last character.
  int Text(int x, int y, const std::string& text, Rgb c, int scale = 1);
  // The width Text would draw.
  static int TextWidth(const std::string& text, int scale = 1);
  std::string EncodePng() const;
  absl::Status WritePng(const std::string& path) const;

 private:
  int width_, height_;
  std::vector<uint8_t> pixels_;  // RGB, row-major
};

}  // namespace duet::gen
