#pragma once
// Machine-readable numbers burnt into simulated video frames: two rows of 32 square blocks
// along the top of the picture (white = 1, most significant bit first), the first row holding
// the frame's number at its stream rate, the second the house timecode frame. Blocks are large
// enough to survive JPEG compression.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet::sim {

inline constexpr int kBurnBlock = 16;  // pixels per block side

// Draws both numbers into an 8-bit grey (or the luma of) image of width >= 32 * kBurnBlock.
void BurnIn(uint8_t* luma, int width, int height, int stride, uint32_t stream_frame,
            uint32_t house_frame);
struct BurntNumbers {
  uint32_t stream_frame;
  uint32_t house_frame;
};
BurntNumbers ReadBurnIn(const uint8_t* luma, int width, int stride);
// The same from a picture scaled down so that a block is `block` pixels wide (a preview).
BurntNumbers ReadBurnIn(const uint8_t* luma, int width, int stride, double block);

// JPEG helpers over libturbojpeg (RAII around its handles).
// A reusable greyscale JPEG encoder writing into a caller's buffer. Thread-compatible.
class GreyJpegEncoder {
 public:
  GreyJpegEncoder();
  ~GreyJpegEncoder();
  // Replaces `out` with the JPEG of `luma` (width x height, one byte a pixel), reusing its
  // capacity.
  absl::Status Encode(const uint8_t* luma, int width, int height, int quality, std::string* out);

 private:
  struct Handle;
  std::unique_ptr<Handle> handle_;
};

absl::StatusOr<std::string> EncodeGreyJpeg(const std::vector<uint8_t>& luma, int width, int height,
                                           int quality);
absl::StatusOr<std::vector<uint8_t>> DecodeJpegToGrey(const std::string& bytes, int* width,
                                                      int* height);

}  // namespace duet::sim
