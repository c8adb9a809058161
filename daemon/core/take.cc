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

namespace {

// A take number written with at least `width` digits, at most four, no more zeros than the
// width asks (as TakeNumberOfFolder reads `_NNN`); nullopt otherwise.
std::optional<int> TakeNumberOfDigits(const std::string& digits, int width) {
  if (digits.size() < static_cast<size_t>(width) || digits.size() > 4) return std::nullopt;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  if (digits.size() > static_cast<size_t>(width) && digits[0] == '0') return std::nullopt;
  const int n = std::stoi(digits);
  if (n < 1 || n > kMaxTakeNumber) return std::nullopt;
  return n;
}

bool SlateChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' || c == '.' ||
         c == ' ';
}

}  // namespace

absl::StatusOr<TakeNameTemplate> TakeNameTemplate::Parse(const std::string& text) {
  TakeNameTemplate t;
  t.text_ = text;
  const auto bad = [&](const std::string& why) {
    return absl::InvalidArgumentError(absl::StrCat("take_name '", text, "': ", why));
  };
  int takes = 0;
  for (size_t i = 0; i < text.size();) {
    if (text[i] == '{') {
      const size_t close = text.find('}', i);
      if (close == std::string::npos) return bad("a '{' is never closed");
      std::string name = text.substr(i + 1, close - i - 1);
      std::string width;
      if (const size_t colon = name.find(':'); colon != std::string::npos) {
        width = name.substr(colon + 1);
        name = name.substr(0, colon);
      }
      if (name.empty()) return bad("an empty field '{}'");
      for (char c : name) {
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) {
          return bad(absl::StrCat("field '", name, "': a field is a scenario key, slate, shot or take ([a-z0-9_])"));
        }
      }
      if (name == "take") {
        ++takes;
        if (!width.empty()) {
          if (width.size() != 2 || width[0] != '0' || width[1] < '1' || width[1] > '4') {
            return bad(absl::StrCat("'{take:", width, "}': the width is :01 to :04"));
          }
          t.width_ = width[1] - '0';
        } else {
          t.width_ = 1;
        }
      } else if (!width.empty()) {
        return bad(absl::StrCat("'{", name, ":", width, "}': only {take} has a width"));
      }
      if (!t.parts_.empty() && t.parts_.back().field) return bad("two fields side by side cannot be told apart: put text between them");
      t.parts_.push_back({true, name});
      i = close + 1;
      continue;
    }
    if (text[i] == '}') return bad("a '}' without its '{'");
    if (!SlateChar(text[i])) return bad(absl::StrCat("'", std::string(1, text[i]), "': use letters, digits, space, '_', '-' or '.'"));
    if (t.parts_.empty() || t.parts_.back().field) t.parts_.push_back({false, ""});
    t.parts_.back().text += text[i];
    ++i;
  }
  if (takes != 1) return bad("it needs {take} (or {take:03}) exactly once, so that every take of the day has its own folder");
  if (!t.parts_.front().field && (t.parts_.front().text[0] == '.' || t.parts_.front().text[0] == ' ')) {
    return bad("a name may not start with '.' or a space");
  }
  return t;
}

const TakeNameTemplate& TakeNameTemplate::Default() {
  static const TakeNameTemplate* t = new TakeNameTemplate(Parse(kDefault).value());
  return *t;
}

absl::StatusOr<std::string> TakeNameTemplate::Render(const std::map<std::string, std::string>& fields, int number) const {
  std::string out;
  for (const Part& p : parts_) {
    if (!p.field) {
      out += p.text;
    } else if (p.text == "take") {
      out += absl::StrFormat("%0*d", width_, number);
    } else {
      const auto it = fields.find(p.text);
      if (it == fields.end() || it->second.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("take_name '", text_, "' needs {", p.text, "}: the take has no ", p.text,
                                                       p.text == "slate" || p.text == "shot" ? "" : " scenario key"));
      }
      for (char c : it->second) {
        if (!SlateChar(c)) {
          return absl::InvalidArgumentError(absl::StrCat("take_name field {", p.text, "} is '", it->second, "', which holds '",
                                                         std::string(1, c), "': a folder name takes letters, digits, space, '_', '-' or '.'"));
        }
      }
      out += it->second;
    }
  }
  if (absl::Status s = ValidateSlate(out); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("take name '", out, "' (take_name '", text_, "'): ", s.message()));
  }
  return out;
}

std::optional<int> TakeNameTemplate::NumberOf(const std::string& folder, const std::map<std::string, std::string>& fields) const {
  std::string prefix, suffix;
  bool after = false;
  for (const Part& p : parts_) {
    std::string piece;
    if (!p.field) {
      piece = p.text;
    } else if (p.text == "take") {
      after = true;
      continue;
    } else {
      const auto it = fields.find(p.text);
      if (it == fields.end()) return std::nullopt;
      piece = it->second;
    }
    (after ? suffix : prefix) += piece;
  }
  if (folder.size() < prefix.size() + suffix.size() + 1 || folder.compare(0, prefix.size(), prefix) != 0 ||
      folder.compare(folder.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return std::nullopt;
  }
  return TakeNumberOfDigits(folder.substr(prefix.size(), folder.size() - prefix.size() - suffix.size()), width_);
}

bool TakeNameTemplate::Matches(const std::string& name) const {
  std::string pattern = "^";
  for (const Part& p : parts_) {
    if (!p.field) {
      for (char c : p.text) {
        if (c == '.' || c == '-') pattern += '\\';
        pattern += c;
      }
    } else {
      pattern += p.text == "take" ? "([0-9]+)" : "[A-Za-z0-9_. -]+";
    }
  }
  pattern += "$";
  std::smatch m;
  if (!std::regex_match(name, m, std::regex(pattern)) || !ValidateSlate(name).ok()) return false;
  return TakeNumberOfDigits(m[1], width_).has_value();
}

}  // namespace duet

