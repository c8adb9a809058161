#pragma once
// Where an installed Duet finds what it ships beside its binaries (the Debian package puts the
// executables in /usr/bin, the generator module in /usr/lib/duet, the default model in
// /usr/share/duet/models/default): relative to the running executable, so a build tree and an
// install each find their own.

#include <filesystem>
#include <string>

namespace duet::gen {

// `<prefix>/<relative>` where <prefix> is the folder above the running executable's.
inline std::string BesideInstall(const std::string& relative) {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return (exe.parent_path().parent_path() / relative).string();
}

// The installed copy when there is one (`<prefix>/<installed>`), else `built` (the build tree's).
inline std::string InstalledOr(const std::string& installed, const std::string& built) {
  std::error_code ec;
  const std::string mine = BesideInstall(installed);
  return std::filesystem::exists(mine, ec) ? mine : built;
}

}  // namespace duet::gen
