// The Live Link realtime packet (community-decoded; reference/hardware.md section 6).

#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"

namespace duet {
namespace {

// Live Link's value order: ARKit's blendshape enum (Jaw and Mouth Left before Right, unlike
// the CSV), then the head and eye angles.
constexpr std::array<const char*, kFaceValues> kLiveLinkOrder = {
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft", "EyeSquintLeft",
    "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight", "EyeLookOutRight", "EyeLookUpRight",
    "EyeSquintRight", "EyeWideRight", "JawForward", "JawLeft", "JawRight", "JawOpen", "MouthClose", "MouthFunnel",
    "MouthPucker", "MouthLeft", "MouthRight", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft",
    "MouthFrownRight", "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight",
    "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper", "MouthPressLeft", "MouthPressRight",
    "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft", "MouthUpperUpRight", "BrowDownLeft",
    "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight", "CheekPuff", "CheekSquintLeft",
    "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut", "HeadYaw", "HeadPitch", "HeadRoll",
    "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"};

class Reader {
 public:
  explicit Reader(std::string_view b) : b_(b) {}
  absl::Status Need(size_t n, const char* what) const {
    if (b_.size() - at_ < n) {
      return absl::InvalidArgumentError(absl::StrCat("Live Link packet: ", what, " needs ", n, " bytes at ", at_, ", ",
                                                     b_.size() - at_, " left"));
    }
    return absl::OkStatus();
  }
  uint8_t U8() { return static_cast<uint8_t>(b_[at_++]); }
  uint32_t U32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v = v << 8 | static_cast<uint8_t>(b_[at_++]);
    return v;
  }
  float F32() {
    const uint32_t u = U32();
    float f;
    std::memcpy(&f, &u, 4);
    return f;
  }
  std::string Bytes(size_t n) {
    std::string s(b_.substr(at_, n));
    at_ += n;
    return s;
  }
  size_t left() const { return b_.size() - at_; }

 private:
  std::string_view b_;
  size_t at_ = 0;
};

void PutU32(std::string* s, uint32_t v) {
  for (int i = 3; i >= 0; --i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

}  // namespace

absl::StatusOr<LiveLinkPacket> ParseLiveLinkPacket(std::string_view bytes) {
  Reader r(bytes);
  LiveLinkPacket p;
  if (absl::Status s = r.Need(1, "version"); !s.ok()) return s;
  p.version = r.U8();
  for (std::string* field : {&p.device_id, &p.subject}) {
    const char* what = field == &p.device_id ? "device id" : "subject";
    if (absl::Status s = r.Need(4, what); !s.ok()) return s;
    const uint32_t n = r.U32();
    if (n > 256) return absl::InvalidArgumentError(absl::StrCat("Live Link packet: ", what, " of ", n, " bytes"));
    if (absl::Status s = r.Need(n, what); !s.ok()) return s;
    *field = r.Bytes(n);
  }
  if (absl::Status s = r.Need(16 + 1, "frame time and count"); !s.ok()) return s;
  p.frame = r.U32();
  p.subframe = r.F32();
  p.rate_num = r.U32();
  p.rate_den = r.U32();
  if (p.rate_num == 0 || p.rate_den == 0) return absl::InvalidArgumentError("Live Link packet: a zero frame rate");
  const size_t count = r.U8();
  if (absl::Status s = r.Need(4 * count, "values"); !s.ok()) return s;
  for (size_t i = 0; i < count; ++i) {
    const float v = r.F32();
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat("Live Link packet: value ", i, " is not finite"));
    p.values.push_back(v);
  }
  if (r.left() != 0) return absl::InvalidArgumentError(absl::StrCat("Live Link packet: ", r.left(), " trailing bytes"));
  return p;
}

std::string EncodeLiveLinkPacket(const LiveLinkPacket& p) {
  std::string s;
  s.push_back(static_cast<char>(p.version));
  PutU32(&s, static_cast<uint32_t>(p.device_id.size()));
  s += p.device_id;
  PutU32(&s, static_cast<uint32_t>(p.subject.size()));
  s += p.subject;
  PutU32(&s, p.frame);
  uint32_t u;
  std::memcpy(&u, &p.subframe, 4);
  PutU32(&s, u);
  PutU32(&s, p.rate_num);
  PutU32(&s, p.rate_den);
  s.push_back(static_cast<char>(p.values.size()));
  for (float v : p.values) {
    std::memcpy(&u, &v, 4);
    PutU32(&s, u);
  }
  return s;
}

const char* LiveLinkValueName(size_t i) { return i < kLiveLinkOrder.size() ? kLiveLinkOrder[i] : ""; }

absl::StatusOr<std::array<float, kFaceValues>> FaceWeightsFromLiveLink(const std::vector<float>& values) {
  if (values.size() != kFaceValues) {
    return absl::InvalidArgumentError(absl::StrCat("Live Link packet with ", values.size(), " values, expected ", kFaceValues));
  }
  std::array<float, kFaceValues> out{};
  for (size_t i = 0; i < kFaceValues; ++i) {
    const int blend = ArkitIndex(kLiveLinkOrder[i]);
    if (blend >= 0) {
      out[static_cast<size_t>(blend)] = values[i];
    } else {
      out[i] = values[i];  // the head and eye angles keep their places (52-60) in both orders
    }
  }
  return out;
}

}  // namespace duet
