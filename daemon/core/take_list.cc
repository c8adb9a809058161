#include "daemon/core/take_list.h"

#include <algorithm>
#include <filesystem>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

std::optional<TakeFolderProblem> ProblemOfFolder(const std::string& root, const std::string& dir,
                                                 const absl::StatusOr<TakeManifest>& m) {
  std::error_code ec;
  const fs::path base(root);
  const std::string place = fs::relative(dir, base, ec).generic_string();
  if (!m.ok()) return TakeFolderProblem{dir, "", absl::StrCat("unreadable take.json: ", m.status().message())};
  if (m->id == place) return std::nullopt;
  const bool original = fs::exists(base / m->id / "take.json");
  return TakeFolderProblem{dir, m->id,
                           original ? absl::StrCat("duplicate take id (the take is at ", m->id, ")")
                                    : absl::StrCat("take.json names take ", m->id, ", not its folder ", place)};
}

std::string TakeListOrder(const TakeManifest& m) {
  // Its start as accepted, else its arm (both to the millisecond), else the folder's creation.
  std::string order = m.created_utc;
  for (const CommandRecord& h : m.history) {
    if (h.command == "arm" && order == m.created_utc) order = h.utc;
  }
  for (const CommandRecord& h : m.history) {
    if (h.command == "start") order = h.utc;
  }
  return order;
}

std::vector<TakeFolder> ScanTakeFolders(const std::string& root, std::vector<TakeFolderProblem>* problems) {
  std::error_code ec;
  std::vector<fs::path> dirs;
  for (const auto& day : fs::directory_iterator(root, ec)) {
    if (!day.is_directory()) continue;
    for (const auto& take : fs::directory_iterator(day.path(), ec)) {
      if (fs::exists(take.path() / "take.json")) dirs.push_back(take.path());
    }
  }
  std::sort(dirs.begin(), dirs.end());
  std::vector<TakeFolder> out;
  std::vector<TakeFolderProblem> found;
  const fs::path base(root);
  for (const fs::path& d : dirs) {
    auto m = ReadManifest(d.string());
    if (auto problem = ProblemOfFolder(root, d.string(), m)) {
      found.push_back(std::move(*problem));
      continue;
    }
    TakeFolder f;
    f.dir = d.string();
    f.order = TakeListOrder(*m);
    f.manifest = std::move(*m);
    out.push_back(std::move(f));
  }
  std::stable_sort(out.begin(), out.end(), [](const TakeFolder& a, const TakeFolder& b) {
    return std::tie(a.order, a.manifest.id) < std::tie(b.order, b.manifest.id);
  });
  for (const TakeFolderProblem& p : found) spdlog::debug("takes: {}: {}", p.path, p.problem);
  if (problems != nullptr) *problems = std::move(found);
  return out;
}

absl::StatusOr<std::vector<TakeInfo>> TakeListPage(std::vector<TakeInfo> all, size_t page_size, const std::string& after,
                                                   std::string* next) {
  // The token is the last listed take's sort key: "<order>|<id>".
  std::string after_order, after_id;
  if (!after.empty()) {
    const size_t bar = after.find('|');
    if (bar == std::string::npos || !ValidateTakeId(after.substr(bar + 1)).ok()) {
      return absl::InvalidArgumentError(absl::StrCat("bad page token '", after, "'"));
    }
    after_order = after.substr(0, bar);
    after_id = after.substr(bar + 1);
  }
  std::vector<TakeInfo> page;
  next->clear();
  for (TakeInfo& t : all) {
    if (!after.empty() && std::tie(t.list_order, t.id) <= std::tie(after_order, after_id)) continue;
    if (page_size > 0 && page.size() == page_size) {
      *next = absl::StrCat(page.back().list_order, "|", page.back().id);
      break;
    }
    page.push_back(std::move(t));
  }
  return page;
}

}  // namespace duet
