#include "daemon/shoot/catalog.h"

#include <filesystem>
#include <set>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "duet/base/status_macros.h"
#include "nlohmann/json.hpp"

namespace duet {

namespace fs = std::filesystem;

namespace {

// Each step takes the schema from version i to i + 1. Never edit a step that has shipped: add one.
constexpr const char* kMigrations[] = {
    // 1: takes, their scenario keys, shots.
    R"sql(
CREATE TABLE shots (
  id TEXT PRIMARY KEY, position INTEGER NOT NULL, relationship TEXT NOT NULL, emotion TEXT NOT NULL,
  character_setup TEXT NOT NULL, scenario TEXT NOT NULL, actors TEXT NOT NULL DEFAULT '',
  planned_s REAL, extra TEXT NOT NULL DEFAULT '{}');
CREATE TABLE takes (
  id TEXT PRIMARY KEY, shot TEXT NOT NULL DEFAULT '', slate TEXT NOT NULL, take_number INTEGER NOT NULL,
  state TEXT NOT NULL, start_frame INTEGER NOT NULL DEFAULT -1, stop_frame INTEGER NOT NULL DEFAULT -1,
  start_tc TEXT NOT NULL DEFAULT '', stop_tc TEXT NOT NULL DEFAULT '', length_s REAL NOT NULL DEFAULT 0,
  bytes INTEGER NOT NULL DEFAULT 0, verify TEXT NOT NULL DEFAULT '', select_mark TEXT NOT NULL DEFAULT '',
  notes TEXT NOT NULL DEFAULT '', path TEXT NOT NULL DEFAULT '', list_order TEXT NOT NULL,
  failure TEXT NOT NULL DEFAULT '', manifest_mtime_ns INTEGER NOT NULL DEFAULT 0);
CREATE TABLE take_keys (take_id TEXT NOT NULL, key TEXT NOT NULL, value TEXT NOT NULL, PRIMARY KEY (take_id, key));
CREATE INDEX takes_order ON takes (list_order, id);
)sql",
    // 2: why a take stopped, the offload state per target, indexes for the filters.
    R"sql(
ALTER TABLE takes ADD COLUMN stop_reason TEXT NOT NULL DEFAULT '';
CREATE TABLE offload (
  take_id TEXT NOT NULL, target TEXT NOT NULL, state TEXT NOT NULL, detail TEXT NOT NULL DEFAULT '',
  updated_utc TEXT NOT NULL DEFAULT '', PRIMARY KEY (take_id, target));
CREATE INDEX take_keys_value ON take_keys (key, value);
CREATE INDEX takes_shot ON takes (shot);
)sql",
};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kCatalogSchemaVersion);

constexpr const char* kTakeColumns =
    "id, shot, slate, take_number, state, start_frame, stop_frame, start_tc, stop_tc, length_s, bytes, verify, "
    "select_mark, notes, path, list_order, failure, stop_reason, manifest_mtime_ns";

CatalogTake TakeOfRow(const sql::Statement& st) {
  CatalogTake t;
  t.id = st.Text(0);
  t.shot = st.Text(1);
  t.slate = st.Text(2);
  t.take_number = static_cast<int>(st.Int(3));
  t.state = st.Text(4);
  t.start_frame = st.Int(5);
  t.stop_frame = st.Int(6);
  t.start_timecode = st.Text(7);
  t.stop_timecode = st.Text(8);
  t.length_s = st.Double(9);
  t.bytes = st.Int(10);
  t.verify = st.Text(11);
  t.select = st.Text(12);
  t.notes = st.Text(13);
  t.path = st.Text(14);
  t.list_order = st.Text(15);
  t.failure = st.Text(16);
  t.stop_reason = st.Text(17);
  t.manifest_mtime_ns = st.Int(18);
  return t;
}

absl::StatusOr<int> UserVersion(sql::Database& db) {
  DUET_ASSIGN_OR_RETURN(auto v, db.QueryInt("PRAGMA user_version"));
  return static_cast<int>(v.value_or(0));
}

std::string UtcStamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

// Why the file at `path` cannot serve as the catalog, "" when it can.
std::string Unreadable(sql::Database& db) {
  auto st = db.Prepare("PRAGMA quick_check");
  if (!st.ok()) return std::string(st.status().message());
  auto row = st->Step();
  if (!row.ok()) return std::string(row.status().message());
  if (!*row) return "quick_check returned nothing";
  const std::string result = st->Text(0);
  return result == "ok" ? "" : absl::StrCat("quick_check: ", result);
}

// LIKE's wildcards in `s` escaped with '\'.
std::string LikeEscaped(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '%' || c == '_' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

}  // namespace

absl::Status MigrateCatalog(sql::Database& db, int version) {
  if (version < 1 || version > kCatalogSchemaVersion) {
    return absl::InvalidArgumentError(absl::StrCat("catalog schema version ", version, " is not 1..", kCatalogSchemaVersion));
  }
  DUET_ASSIGN_OR_RETURN(int have, UserVersion(db));
  if (have > kCatalogSchemaVersion) {
    return absl::FailedPreconditionError(absl::StrCat("the catalog's schema version ", have, " is newer than this duetd's (",
                                                      kCatalogSchemaVersion, "): upgrade duetd"));
  }
  for (int v = have; v < version; ++v) {
    DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db));
    DUET_RETURN_IF_ERROR(db.Exec(kMigrations[v]));
    DUET_RETURN_IF_ERROR(db.Exec(absl::StrCat("PRAGMA user_version = ", v + 1)));
    DUET_RETURN_IF_ERROR(tx.Commit());
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Catalog>> Catalog::Open(const std::string& root, CatalogOpenReport* report) {
  CatalogOpenReport local;
  CatalogOpenReport& r = report != nullptr ? *report : local;
  r = CatalogOpenReport{};
  std::error_code ec;
  fs::create_directories(root, ec);
  const std::string path = (fs::path(root) / kCatalogFile).string();
  r.created = !fs::exists(path, ec);
  DUET_ASSIGN_OR_RETURN(sql::Database db, sql::Database::Open(path));
  if (std::string why = r.created ? "" : Unreadable(db); !why.empty()) {
    {
      sql::Database closing = std::move(db);  // closed before the rename
    }
    const std::string aside = absl::StrCat(path, ".corrupt-", UtcStamp());
    fs::rename(path, aside, ec);
    if (ec) return absl::InternalError(absl::StrCat("cannot move the unreadable catalog ", path, " aside: ", ec.message()));
    for (const char* suffix : {"-wal", "-shm"}) {
      if (fs::exists(path + suffix)) fs::rename(path + suffix, aside + suffix, ec);
    }
    r.moved_aside = aside;
    r.why_moved = why;
    r.created = true;
    DUET_ASSIGN_OR_RETURN(db, sql::Database::Open(path));
  }
  DUET_RETURN_IF_ERROR(db.Exec("PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL;"));
  DUET_ASSIGN_OR_RETURN(int have, UserVersion(db));
  if (have > 0 && have < kCatalogSchemaVersion) r.migrated_from = have;
  DUET_RETURN_IF_ERROR(MigrateCatalog(db, kCatalogSchemaVersion));
  return std::unique_ptr<Catalog>(new Catalog(path, std::move(db)));
}

absl::StatusOr<int> Catalog::SchemaVersion() {
  std::lock_guard<std::mutex> lock(mu_);
  return UserVersion(db_);
}

absl::Status Catalog::PutTakeLocked(const CatalogTake& t) {
  DUET_ASSIGN_OR_RETURN(sql::Statement st,
                        db_.Prepare(absl::StrCat("INSERT OR REPLACE INTO takes (", kTakeColumns,
                                                 ") VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)")));
  st.Bind(1, t.id).Bind(2, t.shot).Bind(3, t.slate).Bind(4, int64_t{t.take_number}).Bind(5, t.state);
  st.Bind(6, t.start_frame).Bind(7, t.stop_frame).Bind(8, t.start_timecode).Bind(9, t.stop_timecode);
  st.Bind(10, t.length_s).Bind(11, t.bytes).Bind(12, t.verify).Bind(13, t.select).Bind(14, t.notes);
  st.Bind(15, t.path).Bind(16, t.list_order).Bind(17, t.failure).Bind(18, t.stop_reason).Bind(19, t.manifest_mtime_ns);
  DUET_RETURN_IF_ERROR(st.Run());
  DUET_ASSIGN_OR_RETURN(sql::Statement del, db_.Prepare("DELETE FROM take_keys WHERE take_id = ?"));
  DUET_RETURN_IF_ERROR(del.Bind(1, t.id).Run());
  DUET_ASSIGN_OR_RETURN(sql::Statement key, db_.Prepare("INSERT INTO take_keys (take_id, key, value) VALUES (?, ?, ?)"));
  for (const auto& [k, v] : t.scenario) {
    DUET_RETURN_IF_ERROR(key.Bind(1, t.id).Bind(2, k).Bind(3, v).Run());
    DUET_RETURN_IF_ERROR(key.Reset());
  }
  return absl::OkStatus();
}

absl::Status Catalog::PutTake(const CatalogTake& take) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db_));
  DUET_RETURN_IF_ERROR(PutTakeLocked(take));
  return tx.Commit();
}

absl::Status Catalog::RemoveTake(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db_));
  for (const char* q : {"DELETE FROM takes WHERE id = ?", "DELETE FROM take_keys WHERE take_id = ?",
                        "DELETE FROM offload WHERE take_id = ?"}) {
    DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(q));
    DUET_RETURN_IF_ERROR(st.Bind(1, id).Run());
  }
  return tx.Commit();
}

absl::Status Catalog::SetVerify(const std::string& id, const std::string& result) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare("UPDATE takes SET verify = ? WHERE id = ?"));
  DUET_RETURN_IF_ERROR(st.Bind(1, result).Bind(2, id).Run());
  if (db_.changes() == 0) return absl::NotFoundError(absl::StrCat("no take ", id, " in the catalog"));
  return absl::OkStatus();
}

absl::Status Catalog::PutOffload(const std::string& take_id, const CatalogOffload& o) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement has, db_.Prepare("SELECT 1 FROM takes WHERE id = ?"));
  DUET_ASSIGN_OR_RETURN(bool found, has.Bind(1, take_id).Step());
  if (!found) return absl::NotFoundError(absl::StrCat("no take ", take_id, " in the catalog"));
  DUET_ASSIGN_OR_RETURN(sql::Statement st,
                        db_.Prepare("INSERT OR REPLACE INTO offload (take_id, target, state, detail, updated_utc) VALUES (?,?,?,?,?)"));
  return st.Bind(1, take_id).Bind(2, o.target).Bind(3, o.state).Bind(4, o.detail).Bind(5, o.updated_utc).Run();
}

absl::StatusOr<std::map<std::string, std::vector<CatalogOffload>>> Catalog::Offloads(const std::vector<std::string>& ids) {
  std::lock_guard<std::mutex> lock(mu_);
  std::string q = "SELECT take_id, target, state, detail, updated_utc FROM offload";
  if (!ids.empty()) absl::StrAppend(&q, " WHERE take_id IN (", absl::StrJoin(std::vector<std::string>(ids.size(), "?"), ","), ")");
  absl::StrAppend(&q, " ORDER BY take_id, target");
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(q));
  for (size_t i = 0; i < ids.size(); ++i) st.Bind(static_cast<int>(i + 1), ids[i]);
  std::map<std::string, std::vector<CatalogOffload>> out;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    out[st.Text(0)].push_back({st.Text(1), st.Text(2), st.Text(3), st.Text(4)});
  }
  return out;
}

absl::StatusOr<std::vector<CatalogTake>> Catalog::SelectTakesLocked(const std::string& where_sql,
                                                                    const std::vector<std::string>& args, size_t limit) {
  std::string q = absl::StrCat("SELECT ", kTakeColumns, " FROM takes", where_sql.empty() ? "" : " WHERE ", where_sql,
                               " ORDER BY list_order, id");
  if (limit > 0) absl::StrAppend(&q, " LIMIT ", limit);
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(q));
  for (size_t i = 0; i < args.size(); ++i) st.Bind(static_cast<int>(i + 1), args[i]);
  std::vector<CatalogTake> out;
  std::unordered_map<std::string, size_t> at;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    at[st.Text(0)] = out.size();
    out.push_back(TakeOfRow(st));
  }
  if (out.empty()) return out;
  // The selected takes' scenario keys in one query, on the same filter.
  std::string keys_sql = absl::StrCat("SELECT k.take_id, k.key, k.value FROM take_keys k JOIN (SELECT id FROM takes",
                                      where_sql.empty() ? "" : " WHERE ", where_sql, " ORDER BY list_order, id");
  if (limit > 0) absl::StrAppend(&keys_sql, " LIMIT ", limit);
  absl::StrAppend(&keys_sql, ") t ON k.take_id = t.id");
  DUET_ASSIGN_OR_RETURN(sql::Statement keys, db_.Prepare(keys_sql));
  for (size_t i = 0; i < args.size(); ++i) keys.Bind(static_cast<int>(i + 1), args[i]);
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, keys.Step());
    if (!row) break;
    if (auto it = at.find(keys.Text(0)); it != at.end()) out[it->second].scenario[keys.Text(1)] = keys.Text(2);
  }
  return out;
}

absl::StatusOr<std::optional<CatalogTake>> Catalog::GetTake(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(auto rows, SelectTakesLocked("id = ?", {id}, 1));
  if (rows.empty()) return std::optional<CatalogTake>();
  return std::optional<CatalogTake>(std::move(rows.front()));
}

absl::StatusOr<TakePage> Catalog::ListTakes(const TakeQuery& q) {
  std::vector<std::string> where, args;
  auto equal = [&](const char* column, const std::string& value) {
    if (value.empty()) return;
    where.push_back(absl::StrCat(column, " = ?"));
    args.push_back(value);
  };
  equal("state", q.state);
  equal("select_mark", q.select);
  equal("shot", q.shot);
  for (const auto& [k, v] : q.keys) {
    where.push_back("EXISTS (SELECT 1 FROM take_keys k WHERE k.take_id = takes.id AND k.key = ? AND k.value = ?)");
    args.push_back(k);
    args.push_back(v);
  }
  if (!q.notes_contains.empty()) {
    where.push_back("notes LIKE ? ESCAPE '\\'");
    args.push_back(absl::StrCat("%", LikeEscaped(q.notes_contains), "%"));
  }
  if (!q.from_utc.empty()) {
    where.push_back("list_order >= ?");
    args.push_back(q.from_utc);
  }
  if (!q.to_utc.empty()) {
    where.push_back("list_order < ?");
    args.push_back(q.to_utc);
  }
  if (!q.after.empty()) {
    const size_t bar = q.after.find('|');
    if (bar == std::string::npos || bar + 1 == q.after.size()) {
      return absl::InvalidArgumentError(absl::StrCat("bad page token '", q.after, "'"));
    }
    where.push_back("(list_order, id) > (?, ?)");
    args.push_back(q.after.substr(0, bar));
    args.push_back(q.after.substr(bar + 1));
  }
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(auto rows, SelectTakesLocked(absl::StrJoin(where, " AND "), args,
                                                     q.page_size > 0 ? q.page_size + 1 : 0));
  TakePage page;
  if (q.page_size > 0 && rows.size() > q.page_size) {
    rows.resize(q.page_size);
    page.next = absl::StrCat(rows.back().list_order, "|", rows.back().id);
  }
  page.takes = std::move(rows);
  return page;
}

absl::StatusOr<std::optional<CatalogTake>> Catalog::LatestTake(const std::string& state, double min_length_s) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement st,
                        db_.Prepare(absl::StrCat("SELECT ", kTakeColumns,
                                                 " FROM takes WHERE state = ? AND length_s >= ? ORDER BY list_order DESC, id DESC LIMIT 1")));
  st.Bind(1, state).Bind(2, min_length_s);
  DUET_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<CatalogTake>();
  return std::optional<CatalogTake>(TakeOfRow(st));
}

absl::StatusOr<int64_t> Catalog::CountTakes() {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(auto n, db_.QueryInt("SELECT COUNT(*) FROM takes"));
  return n.value_or(0);
}

absl::StatusOr<std::map<std::string, int64_t>> Catalog::TakeStamps() {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare("SELECT id, manifest_mtime_ns FROM takes"));
  std::map<std::string, int64_t> out;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out[st.Text(0)] = st.Int(1);
  }
}

absl::Status Catalog::ReplaceTakes(const std::vector<CatalogTake>& takes, ReindexReport* report) {
  ReindexReport local;
  ReindexReport& r = report != nullptr ? *report : local;
  r = ReindexReport{};
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(auto old_rows, SelectTakesLocked("", {}, 0));
  std::map<std::string, CatalogTake> old;
  for (CatalogTake& t : old_rows) old.emplace(t.id, std::move(t));
  DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db_));
  std::set<std::string> seen;
  for (const CatalogTake& t : takes) {
    seen.insert(t.id);
    auto it = old.find(t.id);
    if (it == old.end()) {
      r.added.push_back(t.id);
    } else if (!(it->second == t)) {
      r.updated.push_back(t.id);
    } else {
      ++r.unchanged;
      continue;
    }
    DUET_RETURN_IF_ERROR(PutTakeLocked(t));
  }
  for (const auto& [id, row] : old) {
    if (seen.count(id)) continue;
    r.removed.push_back(id);
    for (const char* q : {"DELETE FROM takes WHERE id = ?", "DELETE FROM take_keys WHERE take_id = ?",
                          "DELETE FROM offload WHERE take_id = ?"}) {
      DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(q));
      DUET_RETURN_IF_ERROR(st.Bind(1, id).Run());
    }
  }
  return tx.Commit();
}

absl::Status Catalog::PutShots(const std::vector<Shot>& shots) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db_));
  DUET_ASSIGN_OR_RETURN(auto last, db_.QueryInt("SELECT COALESCE(MAX(position), 0) FROM shots"));
  int64_t position = last.value_or(0);
  DUET_ASSIGN_OR_RETURN(
      sql::Statement st,
      db_.Prepare("INSERT INTO shots (id, position, relationship, emotion, character_setup, scenario, actors, planned_s, extra) "
                  "VALUES (?,?,?,?,?,?,?,?,?) ON CONFLICT(id) DO UPDATE SET relationship = excluded.relationship, "
                  "emotion = excluded.emotion, character_setup = excluded.character_setup, scenario = excluded.scenario, "
                  "actors = excluded.actors, planned_s = excluded.planned_s, extra = excluded.extra"));
  for (const Shot& s : shots) {
    st.Bind(1, s.id).Bind(2, ++position).Bind(3, s.relationship).Bind(4, s.emotion).Bind(5, s.character_setup);
    st.Bind(6, s.scenario).Bind(7, absl::StrJoin(s.actors, ";"));
    if (s.planned_s) st.Bind(8, *s.planned_s);
    else st.BindNull(8);
    st.Bind(9, nlohmann::json(s.extra).dump());
    DUET_RETURN_IF_ERROR(st.Run());
    DUET_RETURN_IF_ERROR(st.Reset());
  }
  return tx.Commit();
}

namespace {

Shot ShotOfRow(const sql::Statement& st) {
  Shot s;
  s.id = st.Text(0);
  s.relationship = st.Text(1);
  s.emotion = st.Text(2);
  s.character_setup = st.Text(3);
  s.scenario = st.Text(4);
  for (absl::string_view a : absl::StrSplit(st.Text(5), ';', absl::SkipEmpty())) s.actors.emplace_back(a);
  if (!st.IsNull(6)) s.planned_s = st.Double(6);
  try {
    s.extra = nlohmann::json::parse(st.Text(7)).get<std::map<std::string, std::string>>();
  } catch (const nlohmann::json::exception&) {
    s.extra.clear();
  }
  return s;
}

constexpr const char* kShotColumns = "id, relationship, emotion, character_setup, scenario, actors, planned_s, extra";

}  // namespace

absl::StatusOr<std::vector<Shot>> Catalog::Shots() {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(absl::StrCat("SELECT ", kShotColumns, " FROM shots ORDER BY position")));
  std::vector<Shot> out;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out.push_back(ShotOfRow(st));
  }
}

absl::StatusOr<std::optional<Shot>> Catalog::GetShot(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(sql::Statement st, db_.Prepare(absl::StrCat("SELECT ", kShotColumns, " FROM shots WHERE id = ?")));
  st.Bind(1, id);
  DUET_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<Shot>();
  return std::optional<Shot>(ShotOfRow(st));
}

absl::StatusOr<std::map<std::string, ShotCount>> Catalog::CountByShot() {
  std::lock_guard<std::mutex> lock(mu_);
  DUET_ASSIGN_OR_RETURN(
      sql::Statement st,
      db_.Prepare("SELECT shot, SUM(state IN ('complete', 'recovered')), SUM(select_mark = 'good') FROM takes "
                  "WHERE shot != '' GROUP BY shot"));
  std::map<std::string, ShotCount> out;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out[st.Text(0)] = ShotCount{st.Int(1), st.Int(2)};
  }
}

}  // namespace duet
