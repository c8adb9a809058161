#include "daemon/core/access.h"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/unique_fd.h"

namespace duet {
namespace {

std::string HashOf(const std::string& token) {
  Sha256 h;
  h.Update(token.data(), token.size());
  return h.FinishHex();
}

// Equal without an early exit on the first differing byte.
bool SameHash(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

bool IsHex64(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

bool NameOk(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' || c == '@')) return false;
  }
  return true;
}

long long NowSeconds() {
  return std::chrono::duration_cast<std::chrono::seconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

const char* RoleName(Role r) {
  switch (r) {
    case Role::kObserver:
      return "observer";
    case Role::kOperator:
      return "operator";
    case Role::kAdmin:
      return "admin";
  }
  return "?";
}

absl::StatusOr<Role> ParseRole(const std::string& name) {
  if (name == "observer") return Role::kObserver;
  if (name == "operator") return Role::kOperator;
  if (name == "admin") return Role::kAdmin;
  return absl::InvalidArgumentError(absl::StrCat("role \"", name, "\": must be observer, operator or admin"));
}

absl::StatusOr<NewToken> MakeToken(Role role, const std::string& name) {
  if (!name.empty() && !NameOk(name)) {
    return absl::InvalidArgumentError(
        absl::StrCat("token name \"", name, "\": 1-64 letters, digits, '-', '_', '.' or '@'"));
  }
  unsigned char bytes[32];
  size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t n = ::getrandom(bytes + got, sizeof bytes - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      return absl::InternalError(absl::StrCat("getrandom: ", std::strerror(errno)));
    }
    got += static_cast<size_t>(n);
  }
  NewToken t;
  t.token = "duet_" + absl::WebSafeBase64Escape(std::string(reinterpret_cast<const char*>(bytes), sizeof bytes));
  const std::string hash = HashOf(t.token);
  t.line = absl::StrCat(hash, " ", RoleName(role), " ", name.empty() ? absl::StrCat(RoleName(role), "-", hash.substr(0, 8)) : name);
  return t;
}

absl::Status AppendTokenLine(const std::string& path, const std::string& line) {
  UniqueFd fd(::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0600));
  if (!fd.valid()) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path, ": ", std::strerror(errno)));
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(path, " is not a regular file"));
  }
  if ((st.st_mode & 077) != 0) {
    return absl::PermissionDeniedError(
        absl::StrFormat("%s is open to other users (mode %03o): chmod 600 it first", path, st.st_mode & 0777));
  }
  const std::string text = line + "\n";
  if (::write(fd.get(), text.data(), text.size()) != static_cast<ssize_t>(text.size())) {
    return absl::DataLossError(absl::StrCat("writing ", path, ": ", std::strerror(errno)));
  }
  if (::fsync(fd.get()) != 0) return absl::DataLossError(absl::StrCat("fsync ", path, ": ", std::strerror(errno)));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<AccessPolicy::Entry>> AccessPolicy::Parse(const std::string& text, const std::string& path) {
  std::vector<Entry> out;
  int n = 0;
  for (absl::string_view raw : absl::StrSplit(text, '\n')) {
    ++n;
    std::string line(raw);
    if (const size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::vector<std::string> f = absl::StrSplit(line, ' ', absl::SkipWhitespace());
    if (f.empty()) continue;
    if (f.size() < 2 || f.size() > 3 || !IsHex64(f[0])) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, " line ", n, ": expected \"<sha256 hex> <role> [<name>]\" (duetctl token new writes it)"));
    }
    auto role = ParseRole(f[1]);
    if (!role.ok()) return absl::InvalidArgumentError(absl::StrCat(path, " line ", n, ": ", role.status().message()));
    Entry e{f[0], *role, f.size() == 3 ? f[2] : absl::StrCat("token ", f[0].substr(0, 8))};
    out.push_back(std::move(e));
  }
  return out;
}

absl::StatusOr<std::unique_ptr<AccessPolicy>> AccessPolicy::FromTokenFile(const std::string& token_file) {
  if (token_file.empty()) return absl::InvalidArgumentError("auth.tokens: must name the token file");
  struct stat st {};
  if (::stat(token_file.c_str(), &st) != 0) {
    return absl::NotFoundError(absl::StrCat("auth.tokens: cannot read ", token_file, ": ", std::strerror(errno)));
  }
  auto text = ReadFileToString(token_file);
  if (!text.ok()) return absl::NotFoundError(absl::StrCat("auth.tokens: ", text.status().message()));
  auto entries = Parse(*text, token_file);
  if (!entries.ok()) return absl::InvalidArgumentError(absl::StrCat("auth.tokens: ", entries.status().message()));
  std::unique_ptr<AccessPolicy> p(new AccessPolicy());
  p->path_ = token_file;
  p->entries_ = *std::move(entries);
  p->mtime_ = st.st_mtim;
  p->size_ = st.st_size;
  p->checked_s_ = NowSeconds();
  return p;
}

void AccessPolicy::MaybeReload() const {
  const long long now = NowSeconds();
  if (now == checked_s_) return;
  checked_s_ = now;
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0) return;
  if (st.st_mtim.tv_sec == mtime_.tv_sec && st.st_mtim.tv_nsec == mtime_.tv_nsec && st.st_size == size_) return;
  auto text = ReadFileToString(path_);
  if (!text.ok()) return;
  auto entries = Parse(*text, path_);
  if (!entries.ok()) return;
  entries_ = *std::move(entries);
  mtime_ = st.st_mtim;
  size_ = st.st_size;
}

absl::StatusOr<Caller> AccessPolicy::Authorize(const std::string& authorization, Role needed, const std::string& what) const {
  if (open()) return Caller{"local", Role::kAdmin};
  constexpr char kBearer[] = "Bearer ";
  if (authorization.empty()) {
    return absl::UnauthenticatedError("a token is required (duetctl --token-file FILE, or DUET_TOKEN)");
  }
  if (authorization.rfind(kBearer, 0) != 0 || authorization.size() == sizeof kBearer - 1) {
    return absl::UnauthenticatedError("the authorization metadata must be \"Bearer <token>\"");
  }
  const std::string hash = HashOf(authorization.substr(sizeof kBearer - 1));
  std::lock_guard<std::mutex> lock(mu_);
  MaybeReload();
  for (const Entry& e : entries_) {
    if (!SameHash(e.sha256, hash)) continue;
    if (static_cast<int>(e.role) < static_cast<int>(needed)) {
      return absl::PermissionDeniedError(
          absl::StrCat(e.name, " is ", RoleName(e.role), "; ", what, " needs ", RoleName(needed)));
    }
    return Caller{e.name, e.role};
  }
  return absl::UnauthenticatedError("unknown token");
}

}  // namespace duet
