#include "daemon/core/preview_image.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "duet/base/jpeg.h"
#include "duet/base/status_macros.h"

namespace duet {

struct PreviewEncoder::Handles {
  jpeg::Compressor compress;
  jpeg::Decompressor decompress;
  std::vector<uint8_t> pixels;       // the decoded or coloured preview
  std::vector<uint16_t> depth;       // the downscaled depth
  std::vector<uint32_t> histogram = std::vector<uint32_t>(65536);

  absl::Status Encode(const uint8_t* px, int w, int h, bool grey, int quality, std::string* out) {
    return compress.Compress(px, w, 0, h, grey ? jpeg::Pixels::kGrey : jpeg::Pixels::kRgb,
                             grey ? jpeg::Subsampling::kGrey : jpeg::Subsampling::k420, quality, out);
  }
};

PreviewEncoder::PreviewEncoder(int max_width, int quality)
    : h_(std::make_unique<Handles>()), max_width_(std::max(16, max_width)), quality_(quality) {}
PreviewEncoder::~PreviewEncoder() = default;

absl::Status PreviewEncoder::Color(const std::string& format, const std::string& data, PreviewImage* out) {
  if (format != "jpeg") return absl::InvalidArgumentError(absl::StrCat("no color preview for format \"", format, "\""));
  absl::StatusOr<jpeg::Header> header = h_->decompress.ReadHeader(data);
  if (!header.ok()) return header.status();
  const int w = header->width, h = header->height;
  int pw = 0, ph = 0;
  jpeg::Decompressor::ScaledSize(w, h, max_width_, &pw, &ph);
  const bool grey = header->grey;
  h_->pixels.resize(static_cast<size_t>(pw) * ph * (grey ? 1 : 3));
  DUET_RETURN_IF_ERROR(h_->decompress.Decompress(data, pw, ph, grey ? jpeg::Pixels::kGrey : jpeg::Pixels::kRgb,
                                                 jpeg::Dct::kFast, h_->pixels.data()));
  out->width = pw;
  out->height = ph;
  out->source_width = w;
  out->source_height = h;
  out->legend_min_mm = out->legend_max_mm = 0;
  out->depth16.clear();
  return h_->Encode(h_->pixels.data(), pw, ph, grey, quality_, &out->jpeg);
}

void PreviewEncoder::FalseColour(double fraction, uint8_t rgb[3]) {
  // Red (near) through yellow, green and cyan to blue (far).
  static constexpr std::array<std::array<double, 3>, 5> kStops = {
      {{255, 0, 0}, {255, 255, 0}, {0, 255, 0}, {0, 255, 255}, {0, 0, 255}}};
  const double f = std::clamp(fraction, 0.0, 1.0) * (kStops.size() - 1);
  const size_t i = std::min(kStops.size() - 2, static_cast<size_t>(f));
  const double t = f - static_cast<double>(i);
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<uint8_t>(std::lround(kStops[i][c] + (kStops[i + 1][c] - kStops[i][c]) * t));
}

absl::Status PreviewEncoder::Depth(const std::string& data, int width, int height, PreviewImage* out) {
  if (width <= 0 || height <= 0 || data.size() != static_cast<size_t>(width) * height * 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("a ", width, "x", height, " depth frame of ", data.size(), " bytes"));
  }
  const int step = (width + max_width_ - 1) / max_width_;
  const int pw = width / step, ph = height / step;
  auto& d = h_->depth;
  d.resize(static_cast<size_t>(pw) * ph);
  const auto* bytes = reinterpret_cast<const uint8_t*>(data.data());
  std::fill(h_->histogram.begin(), h_->histogram.end(), 0);
  uint64_t readings = 0;
  for (int y = 0; y < ph; ++y) {
    for (int x = 0; x < pw; ++x) {
      // The centre pixel of each step x step block.
      const size_t at = (static_cast<size_t>(y * step + step / 2) * width + static_cast<size_t>(x * step + step / 2)) * 2;
      const uint16_t mm = static_cast<uint16_t>(bytes[at] | (bytes[at + 1] << 8));
      d[static_cast<size_t>(y) * pw + x] = mm;
      if (mm != 0) {
        ++h_->histogram[mm];
        ++readings;
      }
    }
  }
  uint16_t lo = 0, hi = 0;
  if (readings > 0) {
    const uint64_t lo_rank = readings * 2 / 100, hi_rank = readings * 98 / 100;
    uint64_t seen = 0;
    bool have_lo = false;
    for (size_t mm = 1; mm < h_->histogram.size(); ++mm) {
      seen += h_->histogram[mm];
      if (!have_lo && seen > lo_rank) {
        lo = static_cast<uint16_t>(mm);
        have_lo = true;
      }
      if (seen > hi_rank) {
        hi = static_cast<uint16_t>(mm);
        break;
      }
    }
    lo = static_cast<uint16_t>(lo / 50 * 50);
    hi = static_cast<uint16_t>(std::min(65500, (hi / 50 + 1) * 50));
  }
  h_->pixels.resize(static_cast<size_t>(pw) * ph * 3);
  std::array<std::array<uint8_t, 3>, 256> lut;
  for (size_t i = 0; i < lut.size(); ++i) FalseColour(static_cast<double>(i) / 255.0, lut[i].data());
  const double span = std::max(1, hi - lo);
  for (size_t i = 0; i < d.size(); ++i) {
    uint8_t* px = &h_->pixels[i * 3];
    if (d[i] == 0) {
      px[0] = px[1] = px[2] = 0;
      continue;
    }
    const double f = (static_cast<double>(d[i]) - lo) / span;
    const auto& c = lut[static_cast<size_t>(std::lround(std::clamp(f, 0.0, 1.0) * 255))];
    px[0] = c[0];
    px[1] = c[1];
    px[2] = c[2];
  }
  out->width = pw;
  out->height = ph;
  out->source_width = width;
  out->source_height = height;
  out->legend_min_mm = lo;
  out->legend_max_mm = hi;
  out->depth16.resize(d.size() * 2);
  for (size_t i = 0; i < d.size(); ++i) {
    out->depth16[2 * i] = static_cast<char>(d[i] & 0xff);
    out->depth16[2 * i + 1] = static_cast<char>(d[i] >> 8);
  }
  return h_->Encode(h_->pixels.data(), pw, ph, false, quality_, &out->jpeg);
}

}  // namespace duet
