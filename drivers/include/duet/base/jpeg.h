#pragma once
// The one wrapper of libturbojpeg: its handles (RAII), compression from packed pixels or from
// YUV planes into a caller's reused buffer, and decompression at a chosen scale. The head rig's
// encoder (V4L2), the sim's grey frames and the monitor's previews all go through it.
// Compression always uses turbojpeg's fast DCT (what every encoder here used before there was
// one wrapper), so a JPEG's bytes follow from the pixels, the quality and the subsampling alone;
// decompression takes the DCT the caller asks for. Not thread-safe: one object per thread.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"

namespace duet::jpeg {

enum class Pixels { kGrey, kRgb };
enum class Subsampling { kGrey, k420, k422 };
enum class Dct { kFast, kAccurate };

struct Header {
  int width = 0;
  int height = 0;
  bool grey = false;  // a one-component (greyscale) JPEG
};

class Compressor {
 public:
  Compressor();
  ~Compressor();
  Compressor(const Compressor&) = delete;
  Compressor& operator=(const Compressor&) = delete;

  // `pixels`: `height` rows of `width` grey or RGB pixels, `pitch` bytes apart (0: packed).
  // `out` is resized to the JPEG; its capacity is reused (no allocation once it is big enough).
  absl::Status Compress(const uint8_t* pixels, int width, int pitch, int height, Pixels kind, Subsampling sub,
                        int quality, std::string* out);
  // From Y, U and V planes (`strides` bytes a row each) already subsampled as `sub` says.
  absl::Status CompressPlanes(const uint8_t* const planes[3], int width, const int strides[3], int height,
                              Subsampling sub, int quality, std::string* out);

 private:
  // Sizes `out` and runs `compress` (turbojpeg's return code) into it.
  absl::Status Into(int width, int height, Subsampling sub, std::string* out,
                    absl::FunctionRef<int(unsigned char**, unsigned long*)> compress);
  void* handle_;
};

class Decompressor {
 public:
  Decompressor();
  ~Decompressor();
  Decompressor(const Decompressor&) = delete;
  Decompressor& operator=(const Decompressor&) = delete;

  // DATA_LOSS for bytes that are not a JPEG.
  absl::StatusOr<Header> ReadHeader(std::string_view jpeg);
  // The largest of turbojpeg's decode scales (1/8 .. 1/1) at which `width` fits `max_width`
  // (1/8 when none does); the scaled size.
  static void ScaledSize(int width, int height, int max_width, int* scaled_width, int* scaled_height);
  // Decodes to `width` x `height` (the JPEG's own size or a ScaledSize of it) grey or RGB pixels,
  // packed, into `out`.
  absl::Status Decompress(std::string_view jpeg, int width, int height, Pixels kind, Dct dct, uint8_t* out);

 private:
  void* handle_;
};

}  // namespace duet::jpeg
