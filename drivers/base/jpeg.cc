#include "duet/base/jpeg.h"

#include <turbojpeg.h>

#include "absl/strings/str_cat.h"

namespace duet::jpeg {
namespace {

int Samp(Subsampling s) {
  switch (s) {
    case Subsampling::kGrey: return TJSAMP_GRAY;
    case Subsampling::k420: return TJSAMP_420;
    case Subsampling::k422: return TJSAMP_422;
  }
  return TJSAMP_420;
}

int Format(Pixels p) { return p == Pixels::kGrey ? TJPF_GRAY : TJPF_RGB; }

}  // namespace

Compressor::Compressor() : handle_(tjInitCompress()) {}
Compressor::~Compressor() {
  if (handle_ != nullptr) tjDestroy(handle_);
}

absl::Status Compressor::Compress(const uint8_t* pixels, int width, int pitch, int height, Pixels kind,
                                  Subsampling sub, int quality, std::string* out) {
  return Into(width, height, sub, out, [&](unsigned char** dst, unsigned long* size) {
    return tjCompress2(handle_, pixels, width, pitch, height, Format(kind), dst, size, Samp(sub), quality,
                       TJFLAG_FASTDCT | TJFLAG_NOREALLOC);
  });
}

absl::Status Compressor::CompressPlanes(const uint8_t* const planes[3], int width, const int strides[3], int height,
                                        Subsampling sub, int quality, std::string* out) {
  const unsigned char* src[3] = {planes[0], planes[1], planes[2]};
  return Into(width, height, sub, out, [&](unsigned char** dst, unsigned long* size) {
    return tjCompressFromYUVPlanes(handle_, src, width, strides, height, Samp(sub), dst, size, quality,
                                   TJFLAG_FASTDCT | TJFLAG_NOREALLOC);
  });
}

absl::Status Compressor::Into(int width, int height, Subsampling sub, std::string* out,
                              absl::FunctionRef<int(unsigned char**, unsigned long*)> compress) {
  if (handle_ == nullptr) return absl::InternalError("tjInitCompress failed");
  // `out` sized for the largest JPEG of that image once (kept when it is already big enough).
  const unsigned long bound = tjBufSize(width, height, Samp(sub));
  if (bound == static_cast<unsigned long>(-1)) {
    return absl::InvalidArgumentError(absl::StrCat("JPEG: cannot encode ", width, "x", height));
  }
  if (out->size() < bound) out->resize(bound);
  auto* dst = reinterpret_cast<unsigned char*>(out->data());
  unsigned long size = bound;
  if (compress(&dst, &size) != 0) return absl::InternalError(absl::StrCat("JPEG encode: ", tjGetErrorStr2(handle_)));
  out->resize(size);
  return absl::OkStatus();
}

Decompressor::Decompressor() : handle_(tjInitDecompress()) {}
Decompressor::~Decompressor() {
  if (handle_ != nullptr) tjDestroy(handle_);
}

absl::StatusOr<Header> Decompressor::ReadHeader(std::string_view jpeg) {
  if (handle_ == nullptr) return absl::InternalError("tjInitDecompress failed");
  int w = 0, h = 0, sub = 0, cs = 0;
  if (tjDecompressHeader3(handle_, reinterpret_cast<const unsigned char*>(jpeg.data()), jpeg.size(), &w, &h, &sub,
                          &cs) != 0) {
    return absl::DataLossError(absl::StrCat("not a JPEG: ", tjGetErrorStr2(handle_)));
  }
  return Header{w, h, cs == TJCS_GRAY};
}

void Decompressor::ScaledSize(int width, int height, int max_width, int* scaled_width, int* scaled_height) {
  int n = 0;
  const tjscalingfactor* factors = tjGetScalingFactors(&n);
  tjscalingfactor best{1, 8};
  int best_w = 0;
  for (int i = 0; i < n; ++i) {
    const int sw = TJSCALED(width, factors[i]);
    if (sw <= max_width && sw > best_w && factors[i].num <= factors[i].denom) {
      best = factors[i];
      best_w = sw;
    }
  }
  *scaled_width = TJSCALED(width, best);
  *scaled_height = TJSCALED(height, best);
}

absl::Status Decompressor::Decompress(std::string_view jpeg, int width, int height, Pixels kind, Dct dct,
                                      uint8_t* out) {
  if (handle_ == nullptr) return absl::InternalError("tjInitDecompress failed");
  if (tjDecompress2(handle_, reinterpret_cast<const unsigned char*>(jpeg.data()), jpeg.size(), out, width, 0, height,
                    Format(kind), dct == Dct::kFast ? TJFLAG_FASTDCT : 0) != 0) {
    return absl::DataLossError(absl::StrCat("JPEG decode: ", tjGetErrorStr2(handle_)));
  }
  return absl::OkStatus();
}

}  // namespace duet::jpeg
