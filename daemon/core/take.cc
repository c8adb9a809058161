#include "daemon/core/take.h"

#include "absl/strings/str_cat.h"

namespace duet {

const char* TakeStateName(TakeState s) {
  switch (s) {
    case TakeState::kIdle: return "idle";
    case TakeState::kArmed: return "armed";
    case TakeState::kRecording: return "recording";
    case TakeState::kStopping: return "stopping";
    case TakeState::kFinalizing: return "finalizing";
    case TakeState::kComplete: return "complete";
    case TakeState::kFailed: return "failed";
    case TakeState::kAborted: return "aborted";
    case TakeState::kRecovered: return "recovered";
  }
  return "unknown";
}

std::optional<TakeState> TakeStateFromName(const std::string& name) {
  for (int i = 1; i <= static_cast<int>(TakeState::kRecovered); ++i) {
    if (name == TakeStateName(static_cast<TakeState>(i))) return static_cast<TakeState>(i);
  }
  return std::nullopt;
}

bool IsTerminal(TakeState s) {
  return s == TakeState::kComplete || s == TakeState::kFailed || s == TakeState::kAborted ||
         s == TakeState::kRecovered;
}

absl::Status ValidateSlate(const std::string& slate) {
  if (slate.empty()) return absl::InvalidArgumentError("slate is empty");
  if (slate.size() > 64) return absl::InvalidArgumentError("slate is longer than 64 bytes");
  if (slate[0] == '.' || slate[0] == ' ') {
    return absl::InvalidArgumentError(absl::StrCat("slate '", slate, "' starts with '.' or a space"));
  }
  for (char c : slate) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.' || c == ' ';
    if (!ok) {
      return absl::InvalidArgumentError(absl::StrCat(
          "slate '", slate, "' holds '", std::string(1, c),
          "': use letters, digits, space, '_', '-' or '.' (no path separators)"));
    }
  }
  if (slate.find("..") != std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("slate '", slate, "' contains '..'"));
  }
  return absl::OkStatus();
}

}  // namespace duet
