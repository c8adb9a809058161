#pragma once
// Re-reads every file of a bundle and checks it against take.json: checksums, counts, first
// timecodes, frame continuity, BWF TimeReference, export lengths.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct VerifyReport {
  bool ok = false;
  std::vector<std::string> problems;
  std::vector<std::string> checked;  // one line per file
};

// NOT_FOUND / DATA_LOSS when take.json itself cannot be read; every other finding is a
// problem in the report.
absl::StatusOr<VerifyReport> VerifyBundle(const std::string& bundle_dir);

}  // namespace duet
