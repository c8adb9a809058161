#pragma once
// The scenario shot list a shoot works from (the seed studio's Table 2: a relationship, an
// emotion, a one-sentence character setup and a scenario description per shot), as a file
// gives it: CSV with a header row or JSON. Parsing and checking only, no I/O: a file is taken
// whole or not at all, and a bad row is named by its line and column.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace duet {

struct Shot {
  std::string id;               // "s051": safe in a folder name (ValidateShotId)
  std::string relationship;     // "siblings"
  std::string emotion;          // "joy"
  std::string character_setup;  // one sentence
  std::string scenario;         // the scenario description
  std::vector<std::string> actors;  // optional: who plays it ("001;002" in CSV)
  std::optional<double> planned_s;  // optional: how long the take is meant to run
  std::map<std::string, std::string> extra;  // every other column, kept as a scenario key

  // The scenario keys a take armed on this shot records: relationship, emotion,
  // character_setup, scenario, actors (joined by ';') when given, and every extra column.
  std::map<std::string, std::string> ScenarioKeys() const;
  bool operator==(const Shot&) const = default;
};

// OK for 1-64 bytes of [A-Za-z0-9_.-], not starting with '.', no "..".
absl::Status ValidateShotId(const std::string& id);
// OK for a scenario key a column may become: 1-64 bytes of [a-z0-9_], starting with a letter.
absl::Status ValidateScenarioKey(const std::string& key);

// Every shot of a CSV file (RFC 4180: commas, double-quoted fields with "" for a quote and line
// breaks inside quotes; a UTF-8 byte order mark is skipped). The header names the columns
// (case and surrounding spaces ignored); id, relationship, emotion, character_setup and scenario
// are required. INVALID_ARGUMENT naming `name`, the line and the column of the first bad field:
// a missing column, an empty required field, an unsafe or duplicate id, a planned_s that is no
// positive number, a row with more or fewer fields than the header.
absl::StatusOr<std::vector<Shot>> ParseShotCsv(const std::string& text, const std::string& name = "shot list");
// The same from JSON: an array of objects (or {"shots": [...]}) with those keys; string values
// (planned_s a number, actors an array of strings or a ';'-separated string). Errors name the
// entry (1-based) and the key.
absl::StatusOr<std::vector<Shot>> ParseShotJson(const std::string& text, const std::string& name = "shot list");
// By the text: JSON when its first non-space byte is '[' or '{', CSV otherwise.
absl::StatusOr<std::vector<Shot>> ParseShotList(const std::string& text, const std::string& name = "shot list");

}  // namespace duet
