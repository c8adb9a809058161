#pragma once
// The take folders under a root, as the take list shows them: oldest first (by the accepted
// start, else the arm, both to the millisecond; then by id), a folder whose take.json gives
// another id than its place under the root reported instead of listed, and pages of the list
// that stay stable while takes are added. Reads the folders; decides nothing about takes.

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/manifest.h"
#include "daemon/core/take.h"

namespace duet {

// A folder under the root that the list does not show, and why.
struct TakeFolderProblem {
  std::string path;     // the bundle folder
  std::string id;       // the id its take.json gives ("" when unreadable)
  std::string problem;  // "duplicate take id (the take is at 2026-12-23/a_001)", ...
};

struct TakeFolder {
  std::string dir;    // absolute bundle folder
  std::string order;  // its place in the list: when it started, else was armed (ISO 8601 UTC)
  TakeManifest manifest;
};

// Why the folder `dir` under `root` with take.json `m` is not listed: an unreadable take.json, a
// copy of another take (duplicate id), a take.json naming another folder; nullopt when it is.
std::optional<TakeFolderProblem> ProblemOfFolder(const std::string& root, const std::string& dir,
                                                 const absl::StatusOr<TakeManifest>& m);

// A take's place in the list: when it started as accepted, else when it was armed (ISO 8601 UTC,
// to the millisecond, from its history), else when its take.json was created.
std::string TakeListOrder(const TakeManifest& m);

// Every `<root>/<day>/<take>/take.json` in list order; the others in `*problems` (may be null).
std::vector<TakeFolder> ScanTakeFolders(const std::string& root, std::vector<TakeFolderProblem>* problems);

// At most `page_size` takes (0: all) of `all` (in list order, each with its `list_order`) after
// the token `after` ("" for the first page); `*next` is the next page's token, "" on the last.
// INVALID_ARGUMENT for a token that is not one.
absl::StatusOr<std::vector<TakeInfo>> TakeListPage(std::vector<TakeInfo> all, size_t page_size, const std::string& after,
                                                   std::string* next);

}  // namespace duet
