#include "daemon/core/take_catalog.h"

#include <sys/stat.h>

#include <filesystem>
#include <algorithm>
#include <map>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

int64_t MtimeNs(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return 0;
  return int64_t{st.st_mtim.tv_sec} * 1'000'000'000 + st.st_mtim.tv_nsec;
}

int64_t SizeOf(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  return ec ? 0 : static_cast<int64_t>(n);
}

}  // namespace

CatalogTake CatalogRowOf(const std::string& bundle_dir, const TakeManifest& m) {
  CatalogTake t;
  t.id = m.id;
  t.shot = m.shot;
  t.slate = m.slate;
  t.take_number = m.take_number;
  t.state = m.state;
  t.start_frame = m.start_frame;
  t.stop_frame = m.stop_frame;
  t.start_timecode = m.start_timecode;
  t.stop_timecode = m.stop_timecode;
  if (m.start_frame >= 0 && m.stop_frame > m.start_frame && m.house_rate_num > 0) {
    t.length_s = static_cast<double>(m.stop_frame - m.start_frame) * static_cast<double>(m.house_rate_den) /
                 static_cast<double>(m.house_rate_num);
  }
  const fs::path dir(bundle_dir);
  t.bytes = SizeOf(dir / "take.json");
  for (const StreamRecord& s : m.streams) t.bytes += SizeOf(dir / s.file);
  for (const ExportRecord& e : m.exports) t.bytes += SizeOf(dir / e.file);
  for (const DeviceLogRecord& d : m.device_logs) t.bytes += SizeOf(dir / d.file);
  for (const PhoneRecord& p : m.phones) {
    for (const PhoneFileRecord& f : p.files) t.bytes += SizeOf(dir / f.file);
  }
  t.select = m.select;
  t.notes = m.notes;
  t.path = bundle_dir;
  t.list_order = TakeListOrder(m);
  t.failure = m.failure;
  t.stop_reason = m.stop_reason;
  t.scenario = m.scenario;
  t.manifest_mtime_ns = MtimeNs(bundle_dir + "/take.json");
  return t;
}

absl::Status ReindexCatalog(const std::string& root, Catalog& catalog, ReindexReport* report,
                            std::vector<TakeFolderProblem>* problems) {
  DUET_ASSIGN_OR_RETURN(TakePage old, catalog.ListTakes({}));
  std::map<std::string, CatalogTake> before;
  for (CatalogTake& t : old.takes) before.emplace(t.id, std::move(t));
  std::vector<CatalogTake> rows;
  for (const TakeFolder& f : ScanTakeFolders(root, problems)) {
    CatalogTake row = CatalogRowOf(f.dir, f.manifest);
    if (auto it = before.find(row.id); it != before.end() && it->second.manifest_mtime_ns == row.manifest_mtime_ns) {
      row.verify = it->second.verify;
    }
    rows.push_back(std::move(row));
  }
  return catalog.ReplaceTakes(rows, report);
}

absl::StatusOr<std::string> CatalogStaleness(const std::string& root, Catalog& catalog) {
  DUET_ASSIGN_OR_RETURN(auto stamps, catalog.TakeStamps());
  std::error_code ec;
  size_t found = 0;
  for (const auto& day : fs::directory_iterator(root, ec)) {
    if (!day.is_directory()) continue;
    for (const auto& take : fs::directory_iterator(day.path(), ec)) {
      const fs::path json = take.path() / "take.json";
      if (!fs::exists(json)) continue;
      const std::string id = absl::StrCat(day.path().filename().string(), "/", take.path().filename().string());
      auto it = stamps.find(id);
      if (it == stamps.end()) {
        // A copy of a take, or a take.json that names another folder, is never catalogued.
        auto m = ReadManifest(take.path().string());
        if (m.ok() && m->id != id) continue;
        return absl::StrCat("take ", id, " is not in the catalog");
      }
      if (MtimeNs(json.string()) != it->second) return absl::StrCat("take ", id, "'s take.json changed after its row");
      ++found;
    }
  }
  if (found != stamps.size()) return absl::StrCat(stamps.size() - found, " catalogued take(s) have no folder");
  return std::string();
}

std::vector<TakeFolderProblem> UncataloguedFolders(const std::string& root, const std::map<std::string, int64_t>& catalogued) {
  std::vector<TakeFolderProblem> out;
  std::error_code ec;
  for (const auto& day : fs::directory_iterator(root, ec)) {
    if (!day.is_directory()) continue;
    const std::string day_name = day.path().filename().string();
    for (const auto& take : fs::directory_iterator(day.path(), ec)) {
      if (catalogued.count(absl::StrCat(day_name, "/", take.path().filename().string()))) continue;
      if (!fs::exists(take.path() / "take.json")) continue;
      const std::string dir = take.path().string();
      auto m = ReadManifest(dir);
      if (auto problem = ProblemOfFolder(root, dir, m)) {
        out.push_back(std::move(*problem));
      } else {
        out.push_back({dir, m->id, "not in the catalog (duetd --reindex adds it)"});
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const TakeFolderProblem& a, const TakeFolderProblem& b) { return a.path < b.path; });
  return out;
}

}  // namespace duet
