#include "sim/burnin.h"

#include <turbojpeg.h>

#include <memory>

#include "absl/strings/str_cat.h"

namespace duet::sim {
namespace {

struct TjDeleter {
  void operator()(void* h) const { tjDestroy(h); }
};
using TjHandle = std::unique_ptr<void, TjDeleter>;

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
  TjHandle h{tjInitCompress()};
};

GreyJpegEncoder::GreyJpegEncoder() : handle_(std::make_unique<Handle>()) {}
GreyJpegEncoder::~GreyJpegEncoder() = default;

absl::Status GreyJpegEncoder::Encode(const uint8_t* luma, int width, int height, int quality, std::string* out) {
  if (!handle_->h) return absl::InternalError("tjInitCompress failed");
  // Into the frame's own buffer (sized for the worst case once, then reused): no allocation.
  const unsigned long bound = tjBufSize(width, height, TJSAMP_GRAY);
  if (out->size() < bound) out->resize(bound);
  auto* dst = reinterpret_cast<unsigned char*>(out->data());
  unsigned long size = bound;
  if (tjCompress2(handle_->h.get(), luma, width, width, height, TJPF_GRAY, &dst, &size, TJSAMP_GRAY, quality,
                  TJFLAG_FASTDCT | TJFLAG_NOREALLOC) != 0) {
    return absl::InternalError(absl::StrCat("tjCompress2: ", tjGetErrorStr2(handle_->h.get())));
  }
  out->resize(size);
  return absl::OkStatus();
}

absl::StatusOr<std::string> EncodeGreyJpeg(const std::vector<uint8_t>& luma, int width, int height,
                                           int quality) {
  TjHandle h(tjInitCompress());
  if (!h) return absl::InternalError("tjInitCompress failed");
  unsigned char* out = nullptr;
  unsigned long size = 0;
  if (tjCompress2(h.get(), luma.data(), width, width, height, TJPF_GRAY, &out, &size, TJSAMP_GRAY,
                  quality, TJFLAG_FASTDCT) != 0) {
    return absl::InternalError(absl::StrCat("tjCompress2: ", tjGetErrorStr2(h.get())));
  }
  std::string jpeg(reinterpret_cast<const char*>(out), size);
  tjFree(out);
  return jpeg;
}

absl::StatusOr<std::vector<uint8_t>> DecodeJpegToGrey(const std::string& jpeg, int* width,
                                                      int* height) {
  TjHandle h(tjInitDecompress());
  if (!h) return absl::InternalError("tjInitDecompress failed");
  int w = 0, ht = 0, sub = 0, cs = 0;
  auto* src = reinterpret_cast<const unsigned char*>(jpeg.data());
  if (tjDecompressHeader3(h.get(), src, jpeg.size(), &w, &ht, &sub, &cs) != 0) {
    return absl::DataLossError(absl::StrCat("not a JPEG: ", tjGetErrorStr2(h.get())));
  }
  std::vector<uint8_t> out(static_cast<size_t>(w) * ht);
  if (tjDecompress2(h.get(), src, jpeg.size(), out.data(), w, w, ht, TJPF_GRAY, 0) != 0) {
    return absl::DataLossError(absl::StrCat("JPEG decode: ", tjGetErrorStr2(h.get())));
  }
  *width = w;
  *height = ht;
  return out;
}

}  // namespace duet::sim
