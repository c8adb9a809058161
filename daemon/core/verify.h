#pragma once
// Re-reads every file of a bundle and checks it against take.json: checksums, counts, first
// timecodes, frame continuity, BWF TimeReference, export lengths.

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

// preview/files.json: each preview file's size and SHA-256, written with the preview.
inline constexpr char kPreviewDigestsFile[] = "files.json";

struct VerifyReport {
  bool ok = false;
  // What the take is, said before the files: "complete", "aborted while armed: nothing was
  // recorded", "aborted while recording: what it kept is checked", "failed: ...".
  std::string state;
  std::vector<std::string> problems;
  std::vector<std::string> checked;  // one line per file
};

// NOT_FOUND / DATA_LOSS when take.json itself cannot be read; every other finding is a
// problem in the report. An aborted or failed take is checked for what it kept (every file it
// lists, whole and with its checksum); `ok` is false only when something kept is damaged.
absl::StatusOr<VerifyReport> VerifyBundle(const std::string& bundle_dir);

}  // namespace duet
