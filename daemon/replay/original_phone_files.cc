#include "daemon/replay/original_phone_files.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "duet/base/checksum.h"
#include "duet/base/unique_fd.h"

namespace duet {

namespace fs = std::filesystem;

absl::StatusOr<PhoneRecord> OriginalPhoneFiles::Original(const std::string& take_id, const std::string& actor) const {
  if (take_dir_.empty()) return absl::NotFoundError("the log is not inside a take folder: the phones' files are not beside it");
  auto m = ReadManifest(take_dir_);
  if (!m.ok()) return m.status();
  if (m->id != take_id) {
    return absl::NotFoundError(absl::StrCat("the phones' files of take ", take_id, " are not beside the log (", take_dir_,
                                            " is take ", m->id, ")"));
  }
  for (const PhoneRecord& r : m->phones) {
    if (r.actor == actor) return r;
  }
  return absl::NotFoundError(absl::StrCat("take ", take_id, " at ", take_dir_, " has no record of ", actor, "'s phone"));
}

absl::StatusOr<int64_t> OriginalPhoneFiles::Copy(const PhoneFileRecord& f, const std::string& dest) const {
  const fs::path rel(f.file);
  bool inside = !f.file.empty() && rel.is_relative();
  for (const fs::path& part : rel) inside = inside && part != "..";
  if (!inside) return absl::InvalidArgumentError(absl::StrCat("phone file \"", f.file, "\" is not a path inside the bundle"));
  const std::string from = (fs::path(take_dir_) / rel).string();
  UniqueFd in(::open(from.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  if (!in.valid()) return absl::NotFoundError(absl::StrCat("cannot open the original's ", from));
  if (!fs::is_regular_file(from)) return absl::InvalidArgumentError(absl::StrCat(from, " is not a regular file"));
  UniqueFd out(::open(dest.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644));
  if (!out.valid()) return absl::InternalError(absl::StrCat("cannot write ", dest));
  Sha256 h;
  int64_t total = 0;
  std::array<char, 1 << 16> buf;
  while (true) {
    const ssize_t n = ::read(in.get(), buf.data(), buf.size());
    if (n < 0) return absl::DataLossError(absl::StrCat("reading ", from, " failed"));
    if (n == 0) break;
    h.Update(buf.data(), static_cast<size_t>(n));
    for (ssize_t done = 0; done < n;) {
      const ssize_t w = ::write(out.get(), buf.data() + done, static_cast<size_t>(n - done));
      if (w <= 0) return absl::DataLossError(absl::StrCat("writing ", dest, " failed"));
      done += w;
    }
    total += n;
  }
  if (const std::string sha = h.FinishHex(); sha != f.sha256) {
    std::error_code ec;
    fs::remove(dest, ec);
    return absl::DataLossError(absl::StrCat(from, " is not the file the phone handed over (SHA-256 ", sha, ", recorded ",
                                            f.sha256, ")"));
  }
  return total;
}

std::string TakeFolderOfLog(const std::string& log_dir) {
  fs::path dir(log_dir);
  if (fs::exists(dir / "take.json")) return dir.string();
  if (dir.filename().empty()) dir = dir.parent_path();
  if (dir.filename() == "devicelog" && fs::exists(dir.parent_path() / "take.json")) return dir.parent_path().string();
  return "";
}

}  // namespace duet
