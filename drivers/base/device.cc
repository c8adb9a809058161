#include "duet/drivers/device.h"

#include "absl/strings/str_cat.h"

namespace duet {

const char* StreamKindName(StreamKind kind) {
  switch (kind) {
    case StreamKind::kAudio: return "audio";
    case StreamKind::kColor: return "color";
    case StreamKind::kDepth: return "depth";
    case StreamKind::kMocap: return "mocap";
    case StreamKind::kFace: return "face";
  }
  return "unknown";
}

std::string Rational::ToString() const {
  return den == 1 ? absl::StrCat(num) : absl::StrCat(num, "/", den);
}

absl::StatusOr<StreamOutput*> StreamOutputs::For(const std::string& stream) const {
  auto it = outputs_.find(stream);
  if (it == outputs_.end() || it->second == nullptr) {
    return absl::NotFoundError(absl::StrCat("no output bound to stream ", stream));
  }
  return it->second;
}

}  // namespace duet
