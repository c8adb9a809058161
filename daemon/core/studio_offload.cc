// The studio's offload (offload.h copies): which takes go to the targets and when, what the
// catalog and the take list say of them, and retention's freeing of local copies.
#include <algorithm>
#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "daemon/core/offload.h"
#include "daemon/core/studio.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

bool Offloadable(const std::string& state) { return state == "complete" || state == "recovered"; }

bool IsReleased(const std::string& dir) {
  std::error_code ec;
  return fs::exists(fs::path(dir) / kReleasedFile, ec);
}

}  // namespace

absl::Status Studio::StartOffload() {
  if (options_.offload.targets.empty()) return absl::OkStatus();
  const fs::path root = fs::weakly_canonical(options_.root).lexically_normal();
  for (const std::string& target : options_.offload.targets) {
    const fs::path t = fs::weakly_canonical(target).lexically_normal();
    const auto inside = [](const fs::path& a, const fs::path& b) {  // a is b or under it
      auto [ai, bi] = std::mismatch(a.begin(), a.end(), b.begin(), b.end());
      return bi == b.end();
    };
    if (inside(t, root) || inside(root, t)) {
      return absl::InvalidArgumentError(absl::StrCat("offload target ", target, " and the take root ", options_.root,
                                                     " overlap: a target must be another folder (another disk)"));
    }
  }
  std::function<void()> retention;
  if (options_.offload_free_below_bytes > 0) retention = [this] { FreeSpace(); };
  offloader_ = std::make_unique<Offloader>(
      options_.offload, clock_, [this](const std::string& id, const OffloadStatus& st) { OffloadChanged(id, st); },
      std::move(retention));
  Offloader* off = offloader_.get();
  offload_listener_ = ListenToManifests(options_.root, [off](const std::string& dir, const TakeManifest& m) {
    if (Offloadable(m.state)) off->Queue(m.id, dir, false);
  });
  if (catalog_ == nullptr) return absl::OkStatus();
  // What the last run left unfinished (or a catalog rebuilt since): queued again; the copier's
  // check of what a target holds makes a take already there quick.
  TakeQuery all;
  auto page = catalog_->ListTakes(all);
  auto rows = catalog_->Offloads();
  if (!page.ok() || !rows.ok()) return absl::OkStatus();
  size_t queued = 0;
  for (const CatalogTake& t : page->takes) {
    if (!Offloadable(t.state)) continue;
    size_t verified = 0;
    if (auto it = rows->find(t.id); it != rows->end()) {
      for (const CatalogOffload& o : it->second) verified += o.state == "verified" && o.target != kLocalTarget;
    }
    if (verified >= options_.offload.targets.size()) continue;
    offloader_->Queue(t.id, t.path, false);
    ++queued;
  }
  if (queued > 0) spdlog::info("offload: {} take(s) queued for {} target(s)", queued, options_.offload.targets.size());
  return absl::OkStatus();
}

void Studio::OffloadChanged(const std::string& id, const OffloadStatus& st) {
  if (catalog_ != nullptr) (void)catalog_->PutOffload(id, {st.target, st.state, st.detail, st.updated_utc});
  if (st.state == "failed" || absl::StartsWith(st.detail, "changed on the target")) {
    StudioEvent e;
    e.type = StudioEvent::Type::kDeviceFault;
    e.monotonic_ns = clock_->Now();
    e.device_id = "offload";
    e.detail = absl::StrCat("take ", id, " to ", st.target, ": ", st.detail);
    e.health = StudioEvent::Health::kDegraded;
    events_.Publish(e);
  }
}

void Studio::QueueOffload(const std::string& id) {
  if (offloader_ == nullptr) return;
  auto dir = ResolveTakeDir(id);
  if (!dir.ok()) return;
  auto m = ReadManifest(*dir);
  if (m.ok() && Offloadable(m->state)) offloader_->Queue(id, *dir, false);
}

absl::StatusOr<TakeInfo> Studio::OffloadTake(const std::string& id, bool check) {
  if (offloader_ == nullptr) {
    return absl::FailedPreconditionError("no offload targets (offload.targets in the config)");
  }
  DUET_ASSIGN_OR_RETURN(auto take, GetTake(id));
  const TakeInfo& info = take.first;
  if (info.state != TakeState::kComplete && info.state != TakeState::kRecovered) {
    return absl::FailedPreconditionError(absl::StrCat(info.id, " is ", TakeStateName(info.state),
                                                      "; only complete or recovered takes are offloaded"));
  }
  offloader_->Queue(info.id, info.path, check);
  DUET_ASSIGN_OR_RETURN(auto now, GetTake(info.id));
  return now.first;
}

void Studio::FillOffload(TakeInfo* info, const std::vector<CatalogOffload>* rows) const {
  info->offload.clear();
  std::vector<OffloadStatus> live;
  if (offloader_ != nullptr) live = offloader_->StatusOf(info->id);
  for (const std::string& target : options_.offload.targets) {
    OffloadStatus st;
    st.target = target;
    st.state = "pending";
    bool found = false;
    for (const OffloadStatus& l : live) {
      if (l.target == target) {
        st = l;
        found = true;
      }
    }
    if (!found && rows != nullptr) {
      for (const CatalogOffload& r : *rows) {
        if (r.target == target) st = {r.target, r.state, r.detail, 0, 0, r.updated_utc};
      }
    }
    if (info->state == TakeState::kComplete || info->state == TakeState::kRecovered || found) info->offload.push_back(st);
  }
  info->released = false;
  if (rows != nullptr) {
    for (const CatalogOffload& r : *rows) info->released = info->released || (r.target == kLocalTarget && r.state == "released");
  }
}

void Studio::FreeSpace() {
  // (On the copier's thread, which may run this before offloader_ is even assigned.)
  if (catalog_ == nullptr) return;
  std::error_code ec;
  const fs::space_info space = fs::space(options_.root, ec);
  if (ec) return;
  const int64_t free_bytes = static_cast<int64_t>(space.available);
  if (free_bytes >= options_.offload_free_below_bytes) return;
  auto page = catalog_->ListTakes(TakeQuery{});
  auto rows = catalog_->Offloads();
  if (!page.ok() || !rows.ok()) return;
  const std::map<std::string, TakeInfo> live = LiveTakes();
  std::vector<FreeCandidate> candidates;
  std::map<std::string, const CatalogTake*> by_id;
  for (const CatalogTake& t : page->takes) {
    if (!Offloadable(t.state) || live.count(t.path)) continue;
    FreeCandidate c{t.id, t.id.substr(0, t.id.find('/')), t.list_order, t.bytes, false};
    size_t verified = 0;
    bool released = false;
    if (auto it = rows->find(t.id); it != rows->end()) {
      for (const CatalogOffload& o : it->second) {
        if (o.target == kLocalTarget) released = released || o.state == "released";
        else verified += o.state == "verified";
      }
    }
    if (released || IsReleased(t.path)) continue;
    c.verified_everywhere = verified >= options_.offload.targets.size();
    candidates.push_back(c);
    by_id[t.id] = &t;
  }
  const std::string today = SessionDate(clock_, device_log_->utc_minus_mono_ns());
  for (const std::string& id : FreeableTakes(candidates, free_bytes, options_.offload_free_below_bytes, today)) {
    const CatalogTake& t = *by_id.at(id);
    absl::Status s = ReleaseTake(t.id, t.path);
    if (!s.ok()) spdlog::warn("offload: the local copy of {} stays: {}", t.id, std::string(s.message()));
  }
}

absl::Status Studio::ReleaseTake(const std::string& id, const std::string& dir) {
  // Each target's copy read again whole, now: a record alone does not free a take.
  CopyTakeOptions co;
  co.check = true;
  co.clock = clock_;
  ByteThrottle throttle(clock_, options_.offload.max_bytes_per_s);
  co.throttle = &throttle;
  DUET_ASSIGN_OR_RETURN(std::string manifest_text, ReadFileToString(dir + "/take.json"));
  nlohmann::json targets = nlohmann::json::array();
  for (const std::string& target : options_.offload.targets) {
    std::vector<std::string> findings;
    DUET_ASSIGN_OR_RETURN(OffloadRecord r, CopyTakeTo(dir, id, target, co, &findings));
    for (const std::string& f : findings) spdlog::warn("offload: take {} on {}: {}", id, target, f);
    if (!r.verified) return absl::DataLossError(absl::StrCat("the copy on ", target, " does not verify: ", r.problem));
    targets.push_back({{"target", target}, {"path", OffloadCopyDir(target, id)}, {"manifest_sha256", r.manifest_sha256},
                       {"verified_utc", r.verified_utc}});
  }
  // Still the take.json the copies were held to (no mark landed meanwhile).
  DUET_ASSIGN_OR_RETURN(std::string now_text, ReadFileToString(dir + "/take.json"));
  if (now_text != manifest_text) return absl::AbortedError("take.json changed while the copies were checked");
  const nlohmann::json released = {{"take", id}, {"released_utc", UtcAt(clock_->UtcNs())}, {"copies", targets}};
  DUET_RETURN_IF_ERROR(WriteFileAtomically((fs::path(dir) / kReleasedFile).string(), released.dump(2) + "\n"));
  int64_t freed = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name == "take.json" || name == kReleasedFile) continue;
    for (fs::recursive_directory_iterator it(entry.path(), ec), end; !ec && it != end; it.increment(ec)) {
      if (it->is_regular_file(ec)) freed += static_cast<int64_t>(it->file_size(ec));
    }
    if (entry.is_regular_file(ec)) freed += static_cast<int64_t>(entry.file_size(ec));
    fs::remove_all(entry.path(), ec);
    if (ec) return absl::InternalError(absl::StrCat(entry.path().string(), ": ", ec.message()));
  }
  spdlog::info("offload: the local copy of {} freed ({} MB; verified on {} target(s), listed in {}/{})", id, freed / 1'000'000,
               options_.offload.targets.size(), dir, kReleasedFile);
  if (catalog_ != nullptr) (void)catalog_->PutOffload(id, {kLocalTarget, "released", absl::StrCat(freed, " bytes freed"), UtcAt(clock_->UtcNs())});
  return absl::OkStatus();
}

}  // namespace duet
