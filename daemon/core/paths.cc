#include "daemon/core/paths.h"

#include <sys/stat.h>

#include <filesystem>

#include "absl/strings/str_cat.h"

namespace duet {

namespace fs = std::filesystem;

bool SafeRelativePath(const std::string& f) {
  if (f.empty() || f[0] == '/') return false;
  size_t start = 0;
  while (start <= f.size()) {
    const size_t end = f.find('/', start);
    const std::string part = f.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (part.empty() || part == "." || part == "..") return false;
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return true;
}

namespace {

// Walks `rel`'s components below `base` with lstat: INVALID_ARGUMENT at the first symlink.
// `*exists`: whether the whole path exists; `*mode`: its st_mode when it does.
absl::Status NoSymlinkBelow(const fs::path& base, const fs::path& rel, bool* exists, mode_t* mode) {
  fs::path at = base;
  *exists = true;
  for (const fs::path& part : rel) {
    at /= part;
    struct stat st {};
    if (::lstat(at.c_str(), &st) != 0) {
      *exists = false;
      return absl::OkStatus();
    }
    if (S_ISLNK(st.st_mode)) {
      return absl::InvalidArgumentError(absl::StrCat(at.string(), " is a symlink: not followed out of the take root"));
    }
    *mode = st.st_mode;
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> ResolveInsideRoot(const std::string& root, const std::string& path) {
  if (path.empty()) return absl::InvalidArgumentError("an empty take path");
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(fs::absolute(root, ec), ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat("the take root ", root, ": ", ec.message()));
  fs::path rel;
  if (path[0] == '/') {
    // An absolute path is accepted inside the root, as the root is spelled or as it resolves.
    fs::path p = fs::path(path).lexically_normal();
    if (!p.has_filename()) p = p.parent_path();  // a trailing slash
    for (const fs::path& r : {fs::path(root).lexically_normal(), base}) {
      const fs::path candidate = p.lexically_relative(r);
      if (!candidate.empty() && SafeRelativePath(candidate.string())) {
        rel = candidate;
        break;
      }
    }
    if (rel.empty()) return absl::InvalidArgumentError(absl::StrCat(path, " is outside the take root ", root));
  } else {
    if (!SafeRelativePath(path)) {
      return absl::InvalidArgumentError(absl::StrCat("\"", path, "\" is not a path inside the take root"));
    }
    rel = path;
  }
  bool exists = false;
  mode_t mode = 0;
  if (absl::Status s = NoSymlinkBelow(base, rel, &exists, &mode); !s.ok()) return s;
  return (fs::path(root) / rel).string();  // the root as spelled: the recorder's own paths
}

absl::StatusOr<std::string> BundleFile(const std::string& dir, const std::string& file) {
  if (!SafeRelativePath(file)) return absl::InvalidArgumentError(absl::StrCat("\"", file, "\" is not a path inside the bundle"));
  bool exists = false;
  mode_t mode = 0;
  if (absl::Status s = NoSymlinkBelow(fs::path(dir), fs::path(file), &exists, &mode); !s.ok()) return s;
  if (!exists) return absl::NotFoundError(absl::StrCat(file, " is missing"));
  if (!S_ISREG(mode)) return absl::InvalidArgumentError(absl::StrCat(file, " is not a regular file"));
  return (fs::path(dir) / file).string();
}

}  // namespace duet
