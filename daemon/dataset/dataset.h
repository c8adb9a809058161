#pragma once
// The dataset release (`./duet dataset build`): the chosen takes of a take root in the InterAct
// dataset's layout (../shared/reference/generator.md 4.3), split by shot so that no shot's takes
// straddle two splits, with a datasheet. Deterministic: the same root, selection and seed give
// the same folder, byte for byte (nothing in it says when it was built).
//
//   <out>/wav/<stem>.wav          each actor's export/<actor>.wav
//   <out>/bvhs/<stem>.bvh         each actor's export/<actor>.bvh (house rate)
//   <out>/face_arkit/<stem>.csv   each actor's export/<actor>_face.csv (Live Link Face layout)
//   <out>/text/<stem>.csv         each actor's export/<actor>_text.csv, when the take has one
//   <out>/actions/<take>.csv      the take's export/actions.csv (SIT / WALK / STAND per frame)
//   <out>/scenarios.db            scenarios, relationships, emotions (SQLite, InterAct's tables)
//   <out>/actors.db               actors and sessions (the pairs per day)
//   <out>/splits/{train,val,test}.txt   take stems, one per line
//   <out>/datasheet.md, datasheet.json
// where <stem> is `<YYYYMMDD>_<actor id>_<scenario id>` as InterAct names files and <take> the
// same without the actor; a second take of one shot on one day gets `-<take number>` after the
// scenario id. Underscores in ids become '-', so a stem always splits into three fields.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct DatasetOptions {
  std::string root;
  std::string out;
  std::string select = "good";        // the takes marked so; "any": every complete take
  double split[3] = {0.8, 0.1, 0.1};  // train, val, test: fractions of the minutes
  uint64_t seed = 1;
};

// One take going into the release.
struct DatasetTake {
  std::string id;           // "2026-12-24/s051_002"
  std::string group;        // what may not straddle splits: the shot, else the slate
  std::string stem;         // "20261224_s051" (actor left out)
  double minutes = 0;
  std::string split;        // "train", "val", "test"
};

// Assigns every take a split: the groups in an order drawn from `seed` (a Fisher-Yates shuffle on
// a 64-bit SplitMix stream, the same on every platform), each group whole into the first split
// that is still short of its share of the minutes. Deterministic; a group never straddles.
void AssignSplits(std::vector<DatasetTake>* takes, const double split[3], uint64_t seed);

// "0.8/0.1/0.1" -> fractions summing to 1 (within 1e-6); INVALID_ARGUMENT otherwise.
absl::Status ParseSplit(const std::string& text, double out[3]);

struct DatasetReport {
  std::vector<DatasetTake> takes;     // in the release, in id order
  std::vector<std::string> skipped;   // "<id>: why" for takes selected but left out
  double hours = 0;
};

// Builds the release. `out` must not exist or be empty. FAILED_PRECONDITION when no take is
// selected; DATA_LOSS when a file does not match take.json's SHA-256 (nothing is left half done:
// the folder is written beside and renamed into place).
absl::StatusOr<DatasetReport> BuildDataset(const DatasetOptions& options);

}  // namespace duet
