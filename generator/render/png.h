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
  std::string EncodePng() const;
  absl::Status WritePng(const std::string& path) const;

 private:
  int width_, height_;
  std::vector<uint8_t> pixels_;  // RGB, row-major
};

}  // namespace duet::gen
