#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "duet/drivers/mocap.h"

namespace duet {
namespace {

template <typename T>
T ReadLe(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);  // x86-64 and aarch64 Linux are little-endian
  return v;
}

template <typename T>
void WriteLe(std::string* s, T v) {
  char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  s->append(b, sizeof v);
}

}  // namespace

absl::StatusOr<MocapDatagram> ParseViconObjectStream(std::string_view bytes) {
  if (bytes.size() < kViconHeaderSize) {
    return absl::InvalidArgumentError(
        absl::StrCat("vicon datagram of ", bytes.size(), " bytes is shorter than its header"));
  }
  MocapDatagram d;
  d.frame_number = ReadLe<uint32_t>(bytes.data());
  const size_t items = static_cast<uint8_t>(bytes[4]);
  size_t pos = kViconHeaderSize;
  for (size_t i = 0; i < items; ++i) {
    if (bytes.size() - pos < 3) {
      return absl::InvalidArgumentError(absl::StrCat("vicon item ", i, " header cut at ", pos));
    }
    const uint8_t id = static_cast<uint8_t>(bytes[pos]);
    const uint16_t size = ReadLe<uint16_t>(bytes.data() + pos + 1);
    if (bytes.size() - pos - 3 < size) {
      return absl::InvalidArgumentError(absl::StrCat("vicon item ", i, " at ", pos, " of ", size, " bytes runs past the datagram"));
    }
    if (id != 0) {
      // An item type this receiver does not know: its size says how far to skip.
      ++d.unknown_items;
      pos += 3u + size;
      continue;
    }
    if (size != kViconItemSize - 3) {
      return absl::InvalidArgumentError(
          absl::StrCat("vicon item ", i, " at ", pos, " has size ", size, ", expected 72"));
    }
    MocapObject o;
    const char* name = bytes.data() + pos + 3;
    o.name.assign(name, strnlen(name, 24));
    for (char c : o.name) {
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
        return absl::InvalidArgumentError(absl::StrCat("vicon item ", i, " name is not printable"));
      }
    }
    for (int k = 0; k < 3; ++k) {
      o.translation_mm[k] = ReadLe<double>(bytes.data() + pos + 27 + 8 * k);
      o.rotation_rad[k] = ReadLe<double>(bytes.data() + pos + 51 + 8 * k);
      if (!std::isfinite(o.translation_mm[k]) || !std::isfinite(o.rotation_rad[k])) {
        return absl::InvalidArgumentError(absl::StrCat("vicon item ", i, " (", o.name, ") has a value that is not finite"));
      }
    }
    d.objects.push_back(std::move(o));
    pos += kViconItemSize;
  }
  if (pos != bytes.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("vicon datagram has ", bytes.size() - pos, " trailing bytes"));
  }
  return d;
}

absl::StatusOr<std::vector<std::string>> EncodeViconObjectStream(
    uint32_t frame_number, const std::vector<MocapObject>& objects) {
  constexpr size_t kPerDatagram = (kViconMaxDatagram - kViconHeaderSize) / kViconItemSize;
  std::vector<std::string> out;
  for (size_t first = 0; first < objects.size() || out.empty(); first += kPerDatagram) {
    const size_t n = std::min(kPerDatagram, objects.size() - first);
    std::string d;
    WriteLe<uint32_t>(&d, frame_number);
    d.push_back(static_cast<char>(n));
    for (size_t i = first; i < first + n; ++i) {
      const MocapObject& o = objects[i];
      if (o.name.size() > 24) {
        return absl::InvalidArgumentError(absl::StrCat("mocap object name '", o.name, "' > 24 bytes"));
      }
      d.push_back(0);  // ItemID: Tracker reports 0 for objects
      WriteLe<uint16_t>(&d, static_cast<uint16_t>(kViconItemSize - 3));
      std::string name = o.name;
      name.resize(24, '\0');
      d += name;
      for (double v : o.translation_mm) WriteLe<double>(&d, v);
      for (double v : o.rotation_rad) WriteLe<double>(&d, v);
    }
    out.push_back(std::move(d));
    if (objects.empty()) break;
  }
  return out;
}

}  // namespace duet
