#pragma once
// Paths that come from outside (an RPC's take id or folder, a manifest's `file` fields) resolved
// so that nothing outside the take root is read or written: no `..`, no absolute path outside
// the root, no symlink followed out of it.

#include <string>

#include "absl/status/statusor.h"

namespace duet {

// A relative path of plain components: not empty, not absolute, no "", "." or ".." part.
bool SafeRelativePath(const std::string& path);

// `path` (absolute, or relative to `root`) as `root`/<the part below it>, reached through no
// symlink below the root (the root itself may be one). INVALID_ARGUMENT saying which rule it broke. The path need not exist;
// what exists of it is checked.
absl::StatusOr<std::string> ResolveInsideRoot(const std::string& root, const std::string& path);

// The file `file` names inside the bundle `dir`, for reading: a SafeRelativePath, no symlink on
// the way, and a regular file. INVALID_ARGUMENT for a path that leaves the bundle, a symlink or
// something other than a regular file (a device, a FIFO); NOT_FOUND when it is missing.
absl::StatusOr<std::string> BundleFile(const std::string& dir, const std::string& file);

}  // namespace duet
