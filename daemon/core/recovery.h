#pragma once
// Closing takes that a killed daemon left open: WAV headers rewritten from the bytes on disk,
// MCAP files rebuilt with their index, the manifest marked recovered with what was lost.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

// Recovers one bundle folder whose take.json is not in a terminal state. Returns the notes it
// added to the manifest.
absl::StatusOr<std::vector<std::string>> RecoverTake(const std::string& bundle_dir);

// Every take folder (<root>/<date>/<name>/take.json) with a non-terminal state.
std::vector<std::string> FindUnfinishedTakes(const std::string& root);

}  // namespace duet
