// The studio's shoot (studio.h): its take catalog (opened and repaired at start, told of every
// take.json), the shot list, arming on a shot, selects, coverage and the filtered take list.

#include <csignal>
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "daemon/core/studio.h"
#include "daemon/core/take_catalog.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

TakeInfo InfoFromRow(const CatalogTake& r) {
  TakeInfo t;
  t.id = r.id;
  t.slate = r.slate;
  t.take_number = r.take_number;
  t.state = TakeStateFromName(r.state).value_or(TakeState::kFailed);
  if (r.start_frame >= 0) t.start_frame = r.start_frame;
  if (r.stop_frame >= 0) t.stop_frame = r.stop_frame;
  t.path = r.path;
  t.failure = r.failure;
  t.scenario = r.scenario;
  t.notes = r.notes;
  t.list_order = r.list_order;
  t.shot = r.shot;
  t.select = r.select;
  t.stop_reason = r.stop_reason;
  t.bytes = r.bytes;
  t.length_s = r.length_s;
  t.verify = r.verify;
  return t;
}

// What a row says beyond a live take's TakeInfo (the live one knows the state better).
TakeInfo Overlay(TakeInfo live, const CatalogTake& row) {
  live.list_order = row.list_order;
  live.bytes = row.bytes;
  live.length_s = row.length_s;
  live.verify = row.verify;
  if (live.select.empty()) live.select = row.select;
  return live;
}

ShotStatus StatusOf(Shot shot, const std::map<std::string, ShotCount>& counts) {
  ShotStatus s;
  if (auto it = counts.find(shot.id); it != counts.end()) {
    s.captured = it->second.captured;
    s.good = it->second.good;
  }
  s.shot = std::move(shot);
  return s;
}

}  // namespace

void Studio::OpenCatalog() {
  CatalogOpenReport report;
  auto cat = Catalog::Open(options_.root, &report);
  if (!cat.ok()) {
    catalog_problem_ = std::string(cat.status().message());
    spdlog::error("catalog: {}; takes are listed by scanning the folders, the shoot's commands are off", catalog_problem_);
    return;
  }
  catalog_ = std::move(*cat);
  if (!report.moved_aside.empty()) {
    spdlog::error("catalog: {} was unreadable ({}): moved to {}, rebuilt from the take folders", catalog_->path(),
                  report.why_moved, report.moved_aside);
  }
  if (report.migrated_from > 0) {
    spdlog::info("catalog: schema {} migrated to {}", report.migrated_from, kCatalogSchemaVersion);
  }
  std::string why = report.created ? "it is new" : "";
  if (why.empty()) {
    auto stale = CatalogStaleness(options_.root, *catalog_);
    why = stale.ok() ? *stale : std::string(stale.status().message());
  }
  if (!why.empty()) {
    ReindexReport r;
    if (absl::Status s = ReindexCatalog(options_.root, *catalog_, &r); !s.ok()) {
      spdlog::error("catalog: reindex failed: {}", std::string(s.message()));
    } else {
      spdlog::warn("catalog: reindexed ({}): {} added, {} updated, {} removed, {} unchanged", why, r.added.size(),
                   r.updated.size(), r.removed.size(), r.unchanged);
    }
  }
  const std::string kill_at = options_.kill_before_catalog;
  Catalog* catalog = catalog_.get();
  catalog_listener_ = ListenToManifests(options_.root, [catalog, kill_at](const std::string& dir, const TakeManifest& m) {
    if (!kill_at.empty() && m.state == kill_at) std::raise(SIGKILL);  // fault injection: take.json written, no row
    if (absl::Status s = catalog->PutTake(CatalogRowOf(dir, m)); !s.ok()) {
      spdlog::error("catalog: take {}: {} (the next start repairs it)", m.id, std::string(s.message()));
    }
  });
}

absl::StatusOr<Catalog*> Studio::RequireCatalog() const {
  if (catalog_ == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("the take catalog is unavailable: ",
                                                      catalog_problem_.empty() ? "duetd has not started" : catalog_problem_));
  }
  return catalog_.get();
}

std::string Studio::CatalogProblem() const { return catalog_ == nullptr ? catalog_problem_ : ""; }

std::map<std::string, TakeInfo> Studio::LiveTakes() const {
  std::map<std::string, TakeInfo> live;
  std::lock_guard<std::mutex> lock(mu_);
  if (armed_) live[armed_->path] = *armed_;
  if (recorder_) live[recorder_->info().path] = recorder_->info();
  for (const auto& r : finishing_) live[r->info().path] = r->info();
  return live;
}

absl::StatusOr<std::vector<TakeInfo>> Studio::QueryTakes(const TakeQuery& query, std::string* next,
                                                         std::vector<TakeFolderProblem>* problems) const {
  const bool filtered = !query.state.empty() || !query.select.empty() || !query.shot.empty() || !query.keys.empty() ||
                        !query.notes_contains.empty() || !query.from_utc.empty() || !query.to_utc.empty();
  if (catalog_ == nullptr) {
    if (filtered) DUET_RETURN_IF_ERROR(RequireCatalog().status());
    return TakeListPage(ListTakes(problems), query.page_size, query.after, next);
  }
  if (!query.after.empty()) {
    const size_t bar = query.after.find('|');
    if (bar == std::string::npos || bar + 12 > query.after.size()) {
      return absl::InvalidArgumentError(absl::StrCat("bad page token '", query.after, "'"));
    }
  }
  DUET_ASSIGN_OR_RETURN(TakePage page, catalog_->ListTakes(query));
  if (problems != nullptr && query.after.empty()) {
    DUET_ASSIGN_OR_RETURN(auto stamps, catalog_->TakeStamps());
    *problems = UncataloguedFolders(options_.root, stamps);
  }
  const std::map<std::string, TakeInfo> live = LiveTakes();
  std::vector<TakeInfo> out;
  out.reserve(page.takes.size());
  for (const CatalogTake& row : page.takes) {
    auto it = live.find(row.path);
    out.push_back(it != live.end() ? Overlay(it->second, row) : InfoFromRow(row));
  }
  std::vector<std::string> ids;
  for (const TakeInfo& t : out) ids.push_back(t.id);
  // A long page reads every row rather than bind thousands of ids.
  auto rows = catalog_->Offloads(ids.size() <= 500 ? ids : std::vector<std::string>{});
  for (TakeInfo& t : out) {
    const std::vector<CatalogOffload>* mine = nullptr;
    if (rows.ok()) {
      if (auto it = rows->find(t.id); it != rows->end()) mine = &it->second;
    }
    FillOffload(&t, mine);
  }
  *next = page.next;
  return out;
}

absl::StatusOr<ArmRequest> Studio::WithShot(const ArmRequest& request) const {
  if (request.shot.empty() && !request.next_shot) return request;
  if (!request.shot.empty() && request.next_shot) {
    return absl::InvalidArgumentError("arm on a shot or on the next shot, not both");
  }
  ShotStatus shot;
  if (request.next_shot) {
    DUET_ASSIGN_OR_RETURN(shot, NextShot());
  } else {
    DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
    DUET_ASSIGN_OR_RETURN(auto found, catalog->GetShot(request.shot));
    if (!found) return absl::NotFoundError(absl::StrCat("no shot '", request.shot, "' in the shot list (duetctl shots list)"));
    shot.shot = std::move(*found);
  }
  ArmRequest r = request;
  r.shot = shot.shot.id;
  r.next_shot = false;
  r.planned_s = shot.shot.planned_s.value_or(0);
  if (r.slate.empty()) r.slate = shot.shot.id;
  std::map<std::string, std::string> keys = shot.shot.ScenarioKeys();
  for (const auto& [k, v] : request.scenario) keys[k] = v;  // what the operator typed wins
  r.scenario = std::move(keys);
  return r;
}

absl::StatusOr<size_t> Studio::ImportShots(const std::string& text, const std::string& name, const std::string& who) {
  DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
  DUET_ASSIGN_OR_RETURN(std::vector<Shot> shots, ParseShotList(text, name));
  DUET_RETURN_IF_ERROR(catalog->PutShots(shots));
  spdlog::info("shots: {} imported from {} by {}", shots.size(), name, who.empty() ? "local" : who);
  return shots.size();
}

absl::StatusOr<std::vector<ShotStatus>> Studio::Shots(bool open_only) const {
  DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
  DUET_ASSIGN_OR_RETURN(std::vector<Shot> shots, catalog->Shots());
  DUET_ASSIGN_OR_RETURN(auto counts, catalog->CountByShot());
  std::vector<ShotStatus> out;
  for (Shot& s : shots) {
    ShotStatus st = StatusOf(std::move(s), counts);
    if (!open_only || st.open()) out.push_back(std::move(st));
  }
  return out;
}

absl::StatusOr<std::pair<ShotStatus, std::vector<TakeInfo>>> Studio::GetShot(const std::string& id) const {
  DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
  DUET_ASSIGN_OR_RETURN(auto shot, catalog->GetShot(id));
  if (!shot) return absl::NotFoundError(absl::StrCat("no shot '", id, "' in the shot list"));
  DUET_ASSIGN_OR_RETURN(auto counts, catalog->CountByShot());
  TakeQuery q;
  q.shot = id;
  std::string next;
  DUET_ASSIGN_OR_RETURN(std::vector<TakeInfo> takes, QueryTakes(q, &next));
  return std::make_pair(StatusOf(std::move(*shot), counts), std::move(takes));
}

absl::StatusOr<ShotStatus> Studio::NextShot() const {
  DUET_ASSIGN_OR_RETURN(std::vector<ShotStatus> shots, Shots(false));
  if (shots.empty()) return absl::NotFoundError("no shot list imported (duetctl shots import FILE)");
  for (const ShotStatus& s : shots) {
    if (s.captured == 0) return s;
  }
  for (const ShotStatus& s : shots) {
    if (s.open()) return s;
  }
  return absl::NotFoundError(absl::StrCat("every one of the ", shots.size(), " shots has a take marked good"));
}

absl::StatusOr<TakeInfo> Studio::MarkTake(const MarkRequest& request) {
  static const std::set<std::string> kSelects = {"good", "ng", "hold"};
  if (!kSelects.count(request.select)) {
    return absl::InvalidArgumentError(absl::StrCat("select '", request.select, "': good, ng or hold"));
  }
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveTakeDir(request.id));
  DUET_RETURN_IF_ERROR(CheckNotWrapped(fs::path(dir).parent_path().filename().string(), "a mark"));
  {
    std::lock_guard<std::mutex> edit(ManifestEditMutex());
    DUET_ASSIGN_OR_RETURN(TakeManifest m, ReadManifest(dir));
    const auto state = TakeStateFromName(m.state);
    if (!state || !IsTerminal(*state)) {
      return absl::FailedPreconditionError(absl::StrCat("take ", m.id, " is ", m.state, ": mark it once it has ended"));
    }
    m.select = request.select;
    if (request.note) m.notes = *request.note;
    m.history.push_back(Accepted(request.who, "mark", request.note ? absl::StrCat(request.select, ": ", *request.note)
                                                                    : request.select));
    m.updated_utc = UtcNow();
    DUET_RETURN_IF_ERROR(WriteManifest(dir, m));
  }
  DUET_ASSIGN_OR_RETURN(auto t, GetTake(request.id));
  {
    std::lock_guard<std::mutex> lock(last_mu_);  // `status` shows the last take's select
    if (last_ended_ && last_ended_->id == t.first.id) {
      last_ended_->select = t.first.select;
      last_ended_->notes = t.first.notes;
    }
  }
  return t.first;
}

absl::StatusOr<Coverage> Studio::ShotCoverage() const {
  DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
  DUET_ASSIGN_OR_RETURN(std::vector<Shot> shots, catalog->Shots());
  DUET_ASSIGN_OR_RETURN(auto counts, catalog->CountByShot());
  return CoverageOf(shots, counts);
}

absl::StatusOr<ReindexReport> Studio::Reindex(std::vector<TakeFolderProblem>* problems) {
  DUET_ASSIGN_OR_RETURN(Catalog * catalog, RequireCatalog());
  ReindexReport report;
  DUET_RETURN_IF_ERROR(ReindexCatalog(options_.root, *catalog, &report, problems));
  return report;
}

}  // namespace duet
