// The studio's takes on disk (studio.h): listing, paging, resolving and reading a take folder,
// verifying one, waiting for one to end. The take state machine is in studio.cc.

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "daemon/core/paths.h"
#include "daemon/core/studio.h"
#include "duet/base/status_macros.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

TakeInfo InfoFromManifest(const TakeManifest& m, const std::string& dir) {
  TakeInfo t;
  t.id = m.id;
  t.slate = m.slate;
  t.take_number = m.take_number;
  t.state = TakeStateFromName(m.state).value_or(TakeState::kFailed);
  if (m.start_frame >= 0) t.start_frame = m.start_frame;
  if (m.stop_frame >= 0) t.stop_frame = m.stop_frame;
  t.path = dir;
  t.failure = m.failure;
  t.scenario = m.scenario;
  t.notes = m.notes;
  t.device_starts = m.device_starts;
  t.shot = m.shot;
  t.select = m.select;
  t.stop_reason = m.stop_reason;
  return t;
}

}  // namespace

std::vector<TakeInfo> Studio::ListTakes(std::vector<TakeFolderProblem>* problems) const {
  std::map<std::string, TakeInfo> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (armed_) live[armed_->path] = *armed_;
    if (recorder_) live[recorder_->info().path] = recorder_->info();
    for (const auto& r : finishing_) live[r->info().path] = r->info();
  }
  std::vector<TakeInfo> out;
  for (const TakeFolder& f : ScanTakeFolders(options_.root, problems)) {
    auto it = live.find(f.dir);
    out.push_back(it != live.end() ? it->second : InfoFromManifest(f.manifest, f.dir));
    out.back().list_order = f.order;
  }
  return out;
}

absl::StatusOr<std::vector<TakeInfo>> Studio::ListTakesPage(size_t page_size, const std::string& after, std::string* next,
                                                            std::vector<TakeFolderProblem>* problems) const {
  TakeQuery q;
  q.page_size = page_size;
  q.after = after;
  return QueryTakes(q, next, problems);
}

absl::StatusOr<std::string> Studio::ResolveTakeDir(const std::string& id) const {
  // A take id, or a folder inside the root (absolute, as `take verify DIR` gives it); never a
  // folder outside the root or one reached through a symlink (paths.h).
  if (id.empty() || id[0] != '/') {
    // A take id of the default name (older takes) or of the configured template.
    absl::Status valid = ValidateTakeId(id);
    const size_t slash = id.find('/');
    if (!valid.ok() && slash == 10 && ValidateTakeId(absl::StrCat(id.substr(0, 11), "x_001")).ok() &&
        options_.take_name.Matches(id.substr(11))) {
      valid = absl::OkStatus();
    }
    DUET_RETURN_IF_ERROR(valid);
  }
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveInsideRoot(options_.root, id));
  if (!fs::is_regular_file(fs::symlink_status(fs::path(dir) / "take.json"))) {
    return absl::NotFoundError(id[0] == '/' ? absl::StrCat("no take.json in ", id) : absl::StrCat("no take ", id));
  }
  return dir;
}

absl::StatusOr<std::pair<TakeInfo, std::string>> Studio::GetTake(const std::string& id) const {
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveTakeDir(id));
  DUET_ASSIGN_OR_RETURN(std::string json, ReadFileToString(dir + "/take.json"));
  DUET_ASSIGN_OR_RETURN(TakeManifest m, ManifestFromJson(json));
  TakeInfo info = InfoFromManifest(m, dir);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (recorder_ && recorder_->info().path == dir) info = recorder_->info();
    for (const auto& r : finishing_) {
      if (r->info().path == dir) info = r->info();
    }
  }
  info.device_starts = m.device_starts;
  info.select = m.select;  // a mark is in the file only, whatever a live take's info says
  if (catalog_ != nullptr) {
    if (auto row = catalog_->GetTake(info.id); row.ok() && row->has_value()) {
      info.bytes = (*row)->bytes;
      info.length_s = (*row)->length_s;
      info.verify = (*row)->verify;
      info.list_order = (*row)->list_order;
    }
    auto rows = catalog_->Offloads({info.id});
    const std::vector<CatalogOffload>* mine = nullptr;
    if (rows.ok()) {
      if (auto it = rows->find(info.id); it != rows->end()) mine = &it->second;
    }
    FillOffload(&info, mine);
  } else {
    FillOffload(&info, nullptr);
  }
  info.released = info.released || fs::exists(fs::path(dir) / kReleasedFile);
  return std::make_pair(info, json);
}

absl::StatusOr<VerifyReport> Studio::Verify(const std::string& id_or_path) const {
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveTakeDir(id_or_path));
  VerifyReport report;
  if (fs::exists(fs::path(dir) / kReleasedFile)) {
    // The local copy was freed: the take is checked where its files are.
    DUET_ASSIGN_OR_RETURN(TakeManifest m, ReadManifest(dir));
    std::string tried;
    for (const std::string& target : options_.offload.targets) {
      const std::string copy = OffloadCopyDir(target, m.id);
      auto r = VerifyBundle(copy);
      if (!r.ok()) {
        absl::StrAppend(&tried, tried.empty() ? "" : "; ", target, ": ", r.status().message());
        continue;
      }
      report = std::move(*r);
      report.state = absl::StrCat(report.state, " (the local copy was freed; checked the copy at ", copy, ")");
      tried.clear();
      break;
    }
    if (!tried.empty() || options_.offload.targets.empty()) {
      return absl::UnavailableError(absl::StrCat(m.id, ": the local copy was freed and no target's copy answers",
                                                 tried.empty() ? "" : " (", tried, tried.empty() ? "" : ")"));
    }
  } else {
    DUET_ASSIGN_OR_RETURN(report, VerifyBundle(dir));
  }
  // The outcome on the catalog's row (not in take.json, which a verification only reads).
  if (catalog_ != nullptr) {
    if (auto m = ReadManifest(dir); m.ok()) {
      (void)catalog_->SetVerify(m->id, report.ok ? "ok" : report.problems.empty() ? "failed" : report.problems.front());
    }
  }
  return report;
}

absl::StatusOr<TakeInfo> Studio::WaitForTake(const std::string& id, int timeout_ms) const {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(auto t, GetTake(id));
    if (IsTerminal(t.first.state) || clock_->Now() >= deadline) return t.first;
    SleepUntil(*clock_, std::min(deadline, clock_->Now() + 50 * kNsPerMs));
  }
}

}  // namespace duet
