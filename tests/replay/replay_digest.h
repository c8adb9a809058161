#pragma once
// What a replay test compares: the SHA-256 of every data file of a take (each MCAP, WAV and
// export/ file, by path) and of take.json without the fields a replay may change (when and by
// what it was written, its device logs, and its command history: who gave the commands), one
// "sha256  path" line each, sorted.

#include <filesystem>
#include <map>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "nlohmann/json.hpp"

namespace duet::testing {

inline absl::StatusOr<std::string> ComparableManifest(const std::string& take_dir) {
  auto text = ReadFileToString(take_dir + "/take.json");
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded()) return absl::DataLossError(absl::StrCat(take_dir, "/take.json is not JSON"));
  for (const char* k : {"created_utc", "updated_utc", "software", "device_logs", "history"}) j.erase(k);
  return j.dump(1) + "\n";
}

inline absl::StatusOr<std::string> ReplayDigest(const std::string& take_dir) {
  namespace fs = std::filesystem;
  std::map<std::string, std::string> lines;
  for (const auto& e : fs::recursive_directory_iterator(take_dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), take_dir).string();
    if (rel == "take.json" || rel.starts_with("devicelog/")) continue;
    auto sha = Sha256File(e.path().string());
    if (!sha.ok()) return sha.status();
    lines[rel] = *sha;
  }
  auto manifest = ComparableManifest(take_dir);
  if (!manifest.ok()) return manifest.status();
  Sha256 h;
  h.Update(manifest->data(), manifest->size());
  lines["take.json (without created_utc, updated_utc, software, device_logs)"] = h.FinishHex();  // label kept: expected.txt files name it
  std::string out;
  for (const auto& [path, sha] : lines) out += sha + "  " + path + "\n";
  return out;
}

// What differs between two takes' comparable take.json (a JSON patch from `a` to `b`), for the
// message of a failed digest comparison.
inline std::string ManifestDiff(const std::string& a_dir, const std::string& b_dir) {
  auto a = ComparableManifest(a_dir);
  auto b = ComparableManifest(b_dir);
  if (!a.ok() || !b.ok()) return "(a take.json is unreadable)";
  return nlohmann::json::diff(nlohmann::json::parse(*a), nlohmann::json::parse(*b)).dump(1);
}

}  // namespace duet::testing
