#pragma once
// Who may do what: bearer tokens with roles, kept hashed in a token file (config `auth.tokens`).
//
// Roles, each including the ones below it:
//   observer  status, devices, readiness, takes, verify, monitoring, events, previews' state
//   operator  arm, start, stop, abort, fetch phone files, previews
//   admin     arm over an existing take (overwrite), regenerate over an existing preview
//
// The token file has one token per line, `<sha256 hex of the token> <role> [<name>]`, `#`
// comments and blank lines ignored; `duetctl token new` appends to it. The file is read again
// when it changes (a new token works without a restart). Without a token file every caller is
// the admin "local" (duetd allows that only on loopback). Thread-safe.

#include <ctime>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

enum class Role { kObserver = 1, kOperator = 2, kAdmin = 3 };

const char* RoleName(Role r);
// INVALID_ARGUMENT naming the roles for anything but "observer", "operator", "admin".
absl::StatusOr<Role> ParseRole(const std::string& name);

// The caller a token names, for the logs and the take's history.
struct Caller {
  std::string who;  // the token's name, or "token <first 8 hex of its hash>"; "local" when open
  Role role = Role::kAdmin;
};

// A new random token ("duet_" and 43 base64url characters, 256 bits from getrandom) and the line
// for the token file.
struct NewToken {
  std::string token;
  std::string line;  // "<sha256> <role> <name>"
};
absl::StatusOr<NewToken> MakeToken(Role role, const std::string& name);
// Appends `line` to `path`, creating it mode 0600 (an existing file wider than 0600 is refused:
// tokens must not be readable by others).
absl::Status AppendTokenLine(const std::string& path, const std::string& line);

class AccessPolicy {
 public:
  // Open: no tokens asked.
  AccessPolicy() = default;
  // Reads `token_file`; INVALID_ARGUMENT naming the line for a malformed one, NOT_FOUND for a
  // missing file.
  static absl::StatusOr<std::unique_ptr<AccessPolicy>> FromTokenFile(const std::string& token_file);

  bool open() const { return path_.empty(); }
  // `authorization`: the request's "authorization" metadata ("" when absent). UNAUTHENTICATED
  // for a missing, malformed or unknown token; PERMISSION_DENIED naming the role needed.
  absl::StatusOr<Caller> Authorize(const std::string& authorization, Role needed, const std::string& what) const;

 private:
  struct Entry {
    std::string sha256;
    Role role;
    std::string name;
  };
  static absl::StatusOr<std::vector<Entry>> Parse(const std::string& text, const std::string& path);
  // Re-reads the file when its modification time or size changed (at most once a second); a
  // file that became unreadable or malformed keeps the last good tokens.
  void MaybeReload() const;

  std::string path_;
  mutable std::mutex mu_;
  mutable std::vector<Entry> entries_;
  mutable struct timespec mtime_ {};
  mutable long long size_ = -1;
  mutable long long checked_s_ = 0;
};

}  // namespace duet
