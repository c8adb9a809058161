#include "daemon/shoot/coverage.h"

#include <algorithm>
#include <utility>

namespace duet {

Coverage CoverageOf(const std::vector<Shot>& shots, const std::map<std::string, ShotCount>& counts) {
  Coverage c;
  std::map<std::pair<std::string, std::string>, CoverageCell> cells;
  auto note = [](std::vector<std::string>& order, const std::string& v) {
    if (std::find(order.begin(), order.end(), v) == order.end()) order.push_back(v);
  };
  for (const Shot& s : shots) {
    note(c.relationships, s.relationship);
    note(c.emotions, s.emotion);
    CoverageCell& cell = cells[{s.relationship, s.emotion}];
    cell.relationship = s.relationship;
    cell.emotion = s.emotion;
    ++cell.shots;
    ++c.shots;
    const auto it = counts.find(s.id);
    const ShotCount n = it != counts.end() ? it->second : ShotCount{};
    cell.captured += n.captured;
    cell.good += n.good;
    if (n.captured > 0) ++c.shots_captured;
    else c.not_captured.push_back(s.id);
    if (n.good > 0) ++c.shots_good;
  }
  for (const std::string& r : c.relationships) {
    for (const std::string& e : c.emotions) {
      if (auto it = cells.find({r, e}); it != cells.end()) c.cells.push_back(it->second);
    }
  }
  return c;
}

}  // namespace duet
