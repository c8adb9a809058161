#include "sim/burnin.h"

#include <memory>

#include "duet/base/jpeg.h"

namespace duet::sim {
namespace {

void Row(uint8_t* luma, int stride, int row, uint32_t value) {
  for (int bit = 0; bit < 32; ++bit) {
    const uint8_t v = (value >> (31 - bit)) & 1 ? 255 : 0;
    for (int y = row * kBurnBlock; y < (row + 1) * kBurnBlock; ++y) {
      uint8_t* p = luma + static_cast<size_t>(y) * stride + static_cast<size_t>(bit) * kBurnBlock;
      for (int x = 0; x < kBurnBlock; ++x) p[x] = v;
    }
  }
}

uint32_t ReadRow(const uint8_t* luma, int stride, int row, double block) {
  uint32_t v = 0;
  const auto y = static_cast<size_t>((row + 0.5) * block);
  for (int bit = 0; bit < 32; ++bit) {
    const auto x = static_cast<size_t>((bit + 0.5) * block);
    v = (v << 1) | (luma[y * static_cast<size_t>(stride) + x] > 127 ? 1u : 0u);
  }
  return v;
}

}  // namespace

void BurnIn(uint8_t* luma, int width, int height, int stride, uint32_t stream_frame,
            uint32_t house_frame) {
  if (width < 32 * kBurnBlock || height < 2 * kBurnBlock) return;
  Row(luma, stride, 0, stream_frame);
  Row(luma, stride, 1, house_frame);
}

BurntNumbers ReadBurnIn(const uint8_t* luma, int width, int stride) {
  return ReadBurnIn(luma, width, stride, kBurnBlock);
}

BurntNumbers ReadBurnIn(const uint8_t* luma, int /*width*/, int stride, double block) {
  return {ReadRow(luma, stride, 0, block), ReadRow(luma, stride, 1, block)};
}

struct GreyJpegEncoder::Handle {
  jpeg::Compressor compressor;
};

GreyJpegEncoder::GreyJpegEncoder() : handle_(std::make_unique<Handle>()) {}
GreyJpegEncoder::~GreyJpegEncoder() = default;

absl::Status GreyJpegEncoder::Encode(const uint8_t* luma, int width, int height, int quality, std::string* out) {
  // Into the frame's own buffer (sized for the worst case once, then reused): no allocation.
  return handle_->compressor.Compress(luma, width, width, height, jpeg::Pixels::kGrey, jpeg::Subsampling::kGrey,
                                      quality, out);
}

absl::StatusOr<std::string> EncodeGreyJpeg(const std::vector<uint8_t>& luma, int width, int height,
                                           int quality) {
  jpeg::Compressor compressor;
  std::string out;
  if (absl::Status s = compressor.Compress(luma.data(), width, width, height, jpeg::Pixels::kGrey,
                                           jpeg::Subsampling::kGrey, quality, &out);
      !s.ok()) {
    return s;
  }
  return out;
}

absl::StatusOr<std::vector<uint8_t>> DecodeJpegToGrey(const std::string& bytes, int* width,
                                                      int* height) {
  jpeg::Decompressor d;
  absl::StatusOr<jpeg::Header> header = d.ReadHeader(bytes);
  if (!header.ok()) return header.status();
  std::vector<uint8_t> out(static_cast<size_t>(header->width) * header->height);
  if (absl::Status s = d.Decompress(bytes, header->width, header->height, jpeg::Pixels::kGrey, jpeg::Dct::kAccurate,
                                    out.data());
      !s.ok()) {
    return s;
  }
  *width = header->width;
  *height = header->height;
  return out;
}

}  // namespace duet::sim
