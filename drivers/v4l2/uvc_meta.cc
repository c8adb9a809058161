// UVC metadata buffers (V4L2_META_FMT_UVC 'UVCH', V4L2_META_FMT_D4XX 'D4XX'): per payload
// header a block {u64 ts (host order), u16 sof (host order), u8 length, u8 flags, ...}, where
// `length` counts the payload header from its length byte on. The header holds the PTS (4 bytes)
// when flags bit 2 is set and the SCR (4-byte STC, 2-byte SOF) when bit 3 is; D4XX cameras
// append Microsoft-style blocks {u32 id, u32 size, ...} (little-endian) after it.

#include <cstring>

#include "absl/strings/str_cat.h"
#include "duet/drivers/v4l2.h"

namespace duet::v4l2 {
namespace {

constexpr uint8_t kHasPts = 1 << 2;
constexpr uint8_t kHasScr = 1 << 3;
constexpr uint32_t kD4xxCaptureTiming = 0x80000001;

template <typename T>
T Load(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

uint32_t Le32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}

}  // namespace

absl::StatusOr<UvcMeta> ParseUvcMeta(std::span<const uint8_t> buf) {
  UvcMeta m;
  size_t at = 0;
  while (at < buf.size()) {
    if (buf.size() - at < 12) {
      return absl::InvalidArgumentError(absl::StrCat("UVC metadata: ", buf.size() - at, " bytes left at ", at, ", a block needs 12"));
    }
    const uint8_t* b = buf.data() + at;
    const uint8_t length = b[10];
    const uint8_t flags = b[11];
    if (length < 2 || buf.size() - at < 10u + length) {
      return absl::InvalidArgumentError(absl::StrCat("UVC metadata: header length ", static_cast<int>(length), " at ", at,
                                                     " runs past the buffer (", buf.size(), " bytes)"));
    }
    UvcMeta h;
    h.host_ns = static_cast<MonoNs>(Load<uint64_t>(b));
    h.usb_sof = Load<uint16_t>(b + 8);
    size_t p = 12;                  // offset in the block after length and flags
    const size_t end = 10u + length;
    if (flags & kHasPts) {
      if (p + 4 > end) return absl::InvalidArgumentError(absl::StrCat("UVC metadata: PTS flagged in a ", static_cast<int>(length), "-byte header"));
      h.has_pts = true;
      h.pts = Le32(b + p);
      p += 4;
    }
    if (flags & kHasScr) {
      if (p + 6 > end) return absl::InvalidArgumentError(absl::StrCat("UVC metadata: SCR flagged in a ", static_cast<int>(length), "-byte header"));
      h.has_scr = true;
      h.scr_stc = Le32(b + p);
      h.scr_sof = static_cast<uint16_t>((b[p + 4] | b[p + 5] << 8) & 0x7FF);
      p += 6;
    }
    // Vendor blocks after the standard header (D4XX).
    while (p + 8 <= end) {
      const uint32_t id = Le32(b + p);
      const uint32_t size = Le32(b + p + 4);
      if (size < 8 || p + size > end) break;
      if (id == kD4xxCaptureTiming && size >= 24) {
        h.has_frame_counter = true;
        h.frame_counter = Le32(b + p + 16);
        h.optical_us = Le32(b + p + 20);
      }
      p += size;
    }
    h.headers = m.headers + 1;
    // Dropped or repeated headers may carry less; keep what an earlier header of the frame gave.
    if (!h.has_pts && m.has_pts) {
      h.has_pts = true;
      h.pts = m.pts;
    }
    if (!h.has_scr && m.has_scr) {
      h.has_scr = true;
      h.scr_stc = m.scr_stc;
      h.scr_sof = m.scr_sof;
    }
    if (!h.has_frame_counter && m.has_frame_counter) {
      h.has_frame_counter = true;
      h.frame_counter = m.frame_counter;
      h.optical_us = m.optical_us;
    }
    m = h;
    at += end;
  }
  if (m.headers == 0) return absl::InvalidArgumentError("UVC metadata: empty buffer");
  return m;
}

}  // namespace duet::v4l2
