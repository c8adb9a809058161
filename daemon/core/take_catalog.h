#pragma once
// The take catalog's rows from take.json (daemon/shoot/catalog.h keeps them): the one
// projection of a manifest into a row, the rebuild of the catalog from the take folders, and
// whether a catalog at start still matches its folders. take.json is the truth; a row is
// written after it and can always be rebuilt from it.

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/manifest.h"
#include "daemon/core/take_list.h"
#include "daemon/shoot/catalog.h"

namespace duet {

// The row of the take whose take.json at `bundle_dir` is `m` (its files' sizes and take.json's
// modification time read from the folder).
CatalogTake CatalogRowOf(const std::string& bundle_dir, const TakeManifest& m);

// Makes the catalog's takes those of the folders under `root` (ScanTakeFolders: a copy or a
// folder whose take.json names another take goes to `problems`, not into the catalog). A row
// keeps its verification when its take.json has not changed since.
absl::Status ReindexCatalog(const std::string& root, Catalog& catalog, ReindexReport* report,
                            std::vector<TakeFolderProblem>* problems = nullptr);

// Why the catalog no longer matches the folders, "" when it does: a take folder it does not
// list, a take.json newer than its row, a row whose folder is gone.
absl::StatusOr<std::string> CatalogStaleness(const std::string& root, Catalog& catalog);

// The take folders under `root` that a catalog holding `catalogued` (take ids) does not list,
// each with why (ProblemOfFolder; a sound take folder the catalog lacks: "not in the catalog").
// Reads only those folders' take.json.
std::vector<TakeFolderProblem> UncataloguedFolders(const std::string& root, const std::map<std::string, int64_t>& catalogued);

}  // namespace duet
