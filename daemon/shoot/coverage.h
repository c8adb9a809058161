#pragma once
// Coverage of a shot list: which relationship x emotion pairs the shoot has captured, and how
// many takes of each are marked good (the seed studio planned its 241 scenarios to cover every
// pair it chose). Pure: computed from the shots and the catalog's counts.

#include <map>
#include <string>
#include <vector>

#include "daemon/shoot/catalog.h"
#include "daemon/shoot/shot_list.h"

namespace duet {

struct CoverageCell {
  std::string relationship, emotion;
  int64_t shots = 0;     // shots of the list with this pair
  int64_t captured = 0;  // their takes that completed
  int64_t good = 0;      // their takes marked good
};

struct Coverage {
  std::vector<std::string> relationships;  // in the list's order of first appearance
  std::vector<std::string> emotions;
  std::vector<CoverageCell> cells;         // every pair with a shot, relationships then emotions in that order
  std::vector<std::string> not_captured;   // shot ids with no completed take, in list order
  int64_t shots = 0, shots_captured = 0, shots_good = 0;
};

Coverage CoverageOf(const std::vector<Shot>& shots, const std::map<std::string, ShotCount>& counts);

}  // namespace duet
