// YUYV and NV12 to JPEG: the chroma is split into planes and libturbojpeg compresses from
// them (duet/base/jpeg.h: tjCompressFromYUVPlanes), so no RGB conversion happens on the way.

#include "absl/strings/str_cat.h"
#include "duet/drivers/v4l2.h"

namespace duet::v4l2 {

absl::Status JpegEncoder::Encode(uint32_t fourcc, int width, int height, std::span<const uint8_t> raw, int quality,
                                 std::string* out) {
  if (width <= 0 || height <= 0 || width % 2 != 0 || height % 2 != 0) {
    return absl::InvalidArgumentError(absl::StrCat("JPEG: ", width, "x", height, " is not an even size"));
  }
  const size_t w = static_cast<size_t>(width), h = static_cast<size_t>(height);
  const uint8_t* planes[3];
  int strides[3];
  jpeg::Subsampling subsamp;
  if (fourcc == FourCc("YUYV")) {
    if (raw.size() < w * h * 2) return absl::InvalidArgumentError(absl::StrCat("YUYV: ", raw.size(), " bytes for ", width, "x", height));
    planes_.resize(w * h * 2);
    uint8_t* y = planes_.data();
    uint8_t* u = y + w * h;
    uint8_t* v = u + w * h / 2;
    for (size_t r = 0; r < h; ++r) {
      const uint8_t* s = raw.data() + r * w * 2;
      for (size_t c = 0; c < w / 2; ++c) {
        y[r * w + 2 * c] = s[4 * c];
        u[r * (w / 2) + c] = s[4 * c + 1];
        y[r * w + 2 * c + 1] = s[4 * c + 2];
        v[r * (w / 2) + c] = s[4 * c + 3];
      }
    }
    planes[0] = y;
    planes[1] = u;
    planes[2] = v;
    strides[0] = width;
    strides[1] = strides[2] = width / 2;
    subsamp = jpeg::Subsampling::k422;
  } else if (fourcc == FourCc("NV12")) {
    if (raw.size() < w * h * 3 / 2) return absl::InvalidArgumentError(absl::StrCat("NV12: ", raw.size(), " bytes for ", width, "x", height));
    planes_.resize(w * h / 2);
    uint8_t* u = planes_.data();
    uint8_t* v = u + w * h / 4;
    const uint8_t* uv = raw.data() + w * h;
    for (size_t i = 0; i < w * h / 4; ++i) {
      u[i] = uv[2 * i];
      v[i] = uv[2 * i + 1];
    }
    planes[0] = raw.data();
    planes[1] = u;
    planes[2] = v;
    strides[0] = width;
    strides[1] = strides[2] = width / 2;
    subsamp = jpeg::Subsampling::k420;
  } else {
    return absl::InvalidArgumentError(absl::StrCat("JPEG: cannot encode ", FourCcName(fourcc)));
  }
  return compressor_.CompressPlanes(planes, width, strides, height, subsamp, quality, out);
}

}  // namespace duet::v4l2
