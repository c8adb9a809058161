// The Live Link Face blendshape CSV: a header `Timecode,BlendShapeCount,<names...>`, then one row
// per frame of the same width, the first cell a timecode `hh:mm:ss:ff.fff`.

#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "duet/drivers/livelink.h"

namespace duet {

absl::StatusOr<PhoneCsvSummary> ReadPhoneCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::string line;
  if (!std::getline(in, line)) return absl::InvalidArgumentError(absl::StrCat(path, ": empty"));
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const std::vector<std::string> header = absl::StrSplit(line, ',');
  if (header.size() < 3 || header[0] != "Timecode" || header[1] != "BlendShapeCount") {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a Live Link Face CSV (header must start Timecode,BlendShapeCount)"));
  }
  PhoneCsvSummary s;
  s.columns = static_cast<int>(header.size());
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> cells = absl::StrSplit(line, ',');
    if (static_cast<int>(cells.size()) != s.columns) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": row ", s.rows + 1, " has ", cells.size(), " cells, the header ", s.columns));
    }
    const std::vector<std::string> tc = absl::StrSplit(cells[0], ':');
    if (tc.size() != 4) return absl::InvalidArgumentError(absl::StrCat(path, ": row ", s.rows + 1, " timecode \"", cells[0], "\""));
    if (s.rows == 0) s.first_timecode = cells[0];
    s.last_timecode = cells[0];
    ++s.rows;
  }
  if (s.rows == 0) return absl::InvalidArgumentError(absl::StrCat(path, ": no rows"));
  return s;
}

}  // namespace duet
