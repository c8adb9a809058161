#include "daemon/core/take.h"

#include <regex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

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

std::string TakeFolderName(const std::string& slate, int number) { return absl::StrFormat("%s_%03d", slate, number); }

std::optional<int> TakeNumberOfFolder(const std::string& folder, const std::string& slate) {
  if (folder.size() < slate.size() + 4 || folder.compare(0, slate.size(), slate) != 0 || folder[slate.size()] != '_') {
    return std::nullopt;
  }
  const std::string digits = folder.substr(slate.size() + 1);
  if (digits.size() < 3 || digits.size() > 4) return std::nullopt;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  if (digits.size() == 4 && digits[0] == '0') return std::nullopt;  // 1000-9999 only, no 0007
  const int n = std::stoi(digits);
  if (n < 1) return std::nullopt;
  return n;
}

absl::Status ValidateTakeId(const std::string& id) {
  static const std::regex kId(R"(^(\d{4}-\d{2}-\d{2})/(.+)_(\d{3,4})$)");
  std::smatch m;
  const auto bad = [&] {
    return absl::InvalidArgumentError(absl::StrCat("bad take id '", id, "' (expected YYYY-MM-DD/slate_NNN, take 001-", kMaxTakeNumber, ")"));
  };
  if (!std::regex_match(id, m, kId)) return bad();
  const std::string slate = m[2];
  if (!ValidateSlate(slate).ok() || !TakeNumberOfFolder(absl::StrCat(slate, "_", std::string(m[3])), slate)) return bad();
  return absl::OkStatus();
}

}  // namespace duet
