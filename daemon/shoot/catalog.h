#pragma once
// The take catalog: `<root>/catalog.sqlite` (SQLite in WAL mode), an index of the takes under a
// root and the shoot's shot list, for queries that a folder scan cannot answer fast (filters,
// paging over thousands of takes, coverage). take.json stays the truth: every row here is
// written from a take.json after it (daemon/core/take_catalog.h), and a reindex rebuilds the
// takes from the folders. The schema carries its version; older files are migrated in place,
// a file SQLite cannot read is moved aside and the catalog starts afresh. Thread-safe.

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/shoot/shot_list.h"
#include "daemon/shoot/sqlite.h"

namespace duet {

inline constexpr int kCatalogSchemaVersion = 2;
inline constexpr const char* kCatalogFile = "catalog.sqlite";

// One take as the catalog keeps it (a projection of its take.json).
struct CatalogTake {
  std::string id;            // "2026-12-24/s051_001"
  std::string shot;          // the shot it was armed on, "" when none
  std::string slate;
  int take_number = 0;
  std::string state;         // take.json's state
  int64_t start_frame = -1, stop_frame = -1;
  std::string start_timecode, stop_timecode;
  double length_s = 0;       // (stop - start) / house rate; 0 before the stop
  int64_t bytes = 0;         // the files take.json lists, as on disk
  std::string verify;        // "", "ok", or the first problem of the last verification
  std::string select;        // "", "good", "ng", "hold"
  std::string notes;
  std::string path;          // the bundle folder
  std::string list_order;    // when it started, else was armed (ISO 8601 UTC): the list's order
  std::string failure;
  std::string stop_reason;   // "", "low_disk", ...
  std::map<std::string, std::string> scenario;
  int64_t manifest_mtime_ns = 0;  // take.json's modification time when the row was written
  bool operator==(const CatalogTake&) const = default;
};

// A take's copy on one offload target (daemon/core/offload.h), as the catalog keeps it: written
// when the copier's state changes; the target's own record is the truth. The target "local" is
// the take root's copy once retention freed it ("released").
struct CatalogOffload {
  std::string target, state, detail, updated_utc;
  bool operator==(const CatalogOffload&) const = default;
};

// A filter and page of the take list. Empty fields do not filter.
struct TakeQuery {
  std::string state, select, shot;
  std::vector<std::pair<std::string, std::string>> keys;  // scenario key = value, all must hold
  std::string notes_contains;                              // a substring of the notes
  std::string from_utc, to_utc;                            // list_order in [from, to)
  size_t page_size = 0;                                    // 0: all
  std::string after;                                       // a page token ("<order>|<id>"), "" first
};

struct TakePage {
  std::vector<CatalogTake> takes;
  std::string next;  // the next page's token, "" on the last page
};

// Takes captured and takes marked good, per shot id.
struct ShotCount {
  int64_t captured = 0;  // takes that completed (complete or recovered)
  int64_t good = 0;
};

// What a reindex changed.
struct ReindexReport {
  std::vector<std::string> added;    // takes in a folder but not in the catalog
  std::vector<std::string> updated;  // rows that differed from their take.json
  std::vector<std::string> removed;  // rows whose folder is gone
  int64_t unchanged = 0;
};

struct CatalogOpenReport {
  bool created = false;       // there was no catalog (or it was moved aside)
  int migrated_from = 0;      // the schema version found, when it was migrated (0: none)
  std::string moved_aside;    // where an unreadable file went, "" when none
  std::string why_moved;
};

// Brings `db` from whatever version it holds up to `version` (1..kCatalogSchemaVersion): each
// step in one transaction. For the catalog and for tests that make an older file.
absl::Status MigrateCatalog(sql::Database& db, int version);

class Catalog {
 public:
  // Opens `<root>/catalog.sqlite`, creating or migrating it; a file that is no database or
  // fails SQLite's quick_check is renamed `catalog.sqlite.corrupt-<UTC>` and a new one made.
  static absl::StatusOr<std::unique_ptr<Catalog>> Open(const std::string& root, CatalogOpenReport* report = nullptr);

  const std::string& path() const { return path_; }
  absl::StatusOr<int> SchemaVersion();

  // Writes the take's row (and its scenario keys), replacing what was there.
  absl::Status PutTake(const CatalogTake& take);
  absl::Status RemoveTake(const std::string& id);
  // Records a verification's outcome ("ok" or its first problem) on the take's row; NOT_FOUND
  // when there is none. Kept across a reindex while the take.json is unchanged.
  absl::Status SetVerify(const std::string& id, const std::string& result);
  absl::StatusOr<std::optional<CatalogTake>> GetTake(const std::string& id);
  // Oldest first (list_order, then id). INVALID_ARGUMENT for a token that is not one.
  absl::StatusOr<TakePage> ListTakes(const TakeQuery& query);
  absl::StatusOr<int64_t> CountTakes();
  // The latest take (in list order) in `state` that lasted at least `min_length_s`.
  absl::StatusOr<std::optional<CatalogTake>> LatestTake(const std::string& state, double min_length_s);
  // take id -> the take.json modification time its row was written from.
  absl::StatusOr<std::map<std::string, int64_t>> TakeStamps();
  // Makes the takes exactly `takes` in one transaction; `report` says what moved.
  absl::Status ReplaceTakes(const std::vector<CatalogTake>& takes, ReindexReport* report);

  // A take's offload state on one target, replacing what was there (NOT_FOUND: no such take).
  absl::Status PutOffload(const std::string& take_id, const CatalogOffload& offload);
  // take id -> its offload rows (by target); only the takes `ids`, or every take when empty.
  absl::StatusOr<std::map<std::string, std::vector<CatalogOffload>>> Offloads(const std::vector<std::string>& ids = {});

  // Adds the shots, replacing those with the same id, in one transaction (all or none); the
  // list keeps the order they were first imported in.
  absl::Status PutShots(const std::vector<Shot>& shots);
  absl::StatusOr<std::vector<Shot>> Shots();
  absl::StatusOr<std::optional<Shot>> GetShot(const std::string& id);
  // Per shot id (only shots with a take): takes captured and marked good.
  absl::StatusOr<std::map<std::string, ShotCount>> CountByShot();

 private:
  Catalog(std::string path, sql::Database db) : path_(std::move(path)), db_(std::move(db)) {}
  absl::Status PutTakeLocked(const CatalogTake& take) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::StatusOr<std::vector<CatalogTake>> SelectTakesLocked(const std::string& where_sql,
                                                             const std::vector<std::string>& args, size_t limit)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const std::string path_;
  std::mutex mu_;
  sql::Database db_ ABSL_GUARDED_BY(mu_);
};

}  // namespace duet
