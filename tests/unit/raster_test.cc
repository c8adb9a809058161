// The preview's labels (finding 15 of the commands issue): Raster::Text draws its 5x7 glyphs.

#include <gtest/gtest.h>

#include "generator/render/png.h"

namespace duet::gen {
namespace {

int Inked(const Raster& r, Rgb ink) {
  int n = 0;
  for (int y = 0; y < r.height(); ++y) {
    for (int x = 0; x < r.width(); ++x) {
      const Rgb c = r.Get(x, y);
      n += c.r == ink.r && c.g == ink.g && c.b == ink.b;
    }
  }
  return n;
}

TEST(RasterTest, TextDrawsEachGlyphAndAdvancesSixPixels) {
  const Rgb paper{255, 255, 255}, ink{10, 20, 30};
  Raster r(64, 16, paper);
  EXPECT_EQ(r.Text(2, 2, "1", ink), 8);
  EXPECT_EQ(Inked(r, ink), 10);  // the 1: a flag, a stem of five, a foot of three
  Raster wide(64, 32, paper);
  EXPECT_EQ(wide.Text(0, 0, "-", ink, 2), 12);
  EXPECT_EQ(Inked(wide, ink), 5 * 4);  // one row of five, each pixel 2x2
  Raster same(64, 16, paper), lower(64, 16, paper);
  same.Text(0, 0, "AB:", ink);
  lower.Text(0, 0, "ab:", ink);
  EXPECT_EQ(same.EncodePng(), lower.EncodePng());
  Raster unknown(64, 16, paper);
  unknown.Text(0, 0, "#", ink);  // no glyph: a space
  EXPECT_EQ(Inked(unknown, ink), 0);
  EXPECT_EQ(Raster::TextWidth("00:00:01:00"), 66);
  Raster clipped(4, 4, paper);
  clipped.Text(-3, -3, "88", ink);  // off the edge: clipped, not a crash
}

}  // namespace
}  // namespace duet::gen
