#pragma once
// Small previews of what the head rigs capture, for watchers: a color frame downscaled and
// re-encoded as JPEG, a depth frame downscaled and false-coloured (near = red, far = blue, no
// reading = black) over a legend range, as JPEG. libturbojpeg does the JPEG work; its scaled
// decode does most of the downscaling of a color frame for free.

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"

namespace duet {

struct PreviewImage {
  std::string jpeg;
  int width = 0, height = 0;            // of the preview
  int source_width = 0, source_height = 0;
  uint16_t legend_min_mm = 0, legend_max_mm = 0;  // depth: the range the colours span
  std::string depth16;  // depth: the downscaled millimetres themselves (16UC1, little-endian)
};

// Thread-compatible (one per thread); keeps its turbojpeg handles and buffers between frames.
class PreviewEncoder {
 public:
  explicit PreviewEncoder(int max_width = 320, int quality = 80);
  ~PreviewEncoder();
  PreviewEncoder(const PreviewEncoder&) = delete;
  PreviewEncoder& operator=(const PreviewEncoder&) = delete;

  // A color frame of the given format ("jpeg": MJPEG as the rigs deliver it) at most
  // max_width wide. INVALID_ARGUMENT for another format, DATA_LOSS for a broken JPEG.
  absl::Status Color(const std::string& format, const std::string& data, PreviewImage* out);
  // A 16UC1 depth frame (little-endian millimetres, 0 = no reading). The legend spans the
  // 2nd to 98th percentile of the readings, widened to whole 50 mm steps.
  absl::Status Depth(const std::string& data, int width, int height, PreviewImage* out);

  // The colour a depth of `fraction` (0 near, 1 far) gets: what a legend draws. RGB.
  static void FalseColour(double fraction, uint8_t rgb[3]);

 private:
  struct Handles;
  std::unique_ptr<Handles> h_;
  const int max_width_;
  const int quality_;
};

}  // namespace duet
