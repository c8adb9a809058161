#pragma once
// A replay's stand-in for the phones' file hand-over: the original take's bundle already holds
// what each phone sent (its blendshape CSV and reference MOV, their SHA-256 in take.json), so a
// replay copies them from there instead of asking a phone. docs/replay.md.

#include <memory>
#include <string>

#include "daemon/service/phones.h"

namespace duet {

// The phone files of the take at `take_dir` (a folder holding take.json). Thread-safe.
class OriginalPhoneFiles final : public PhoneFileSource {
 public:
  explicit OriginalPhoneFiles(std::string take_dir) : take_dir_(std::move(take_dir)) {}
  // NOT_FOUND when the original is another take than `take_id` or has no record of `actor`.
  absl::StatusOr<PhoneRecord> Original(const std::string& take_id, const std::string& actor) const override;
  // INVALID_ARGUMENT for a `file` that leaves the bundle or is not a regular file, DATA_LOSS
  // when the copy's SHA-256 is not the recorded one (the partial copy is removed).
  absl::StatusOr<int64_t> Copy(const PhoneFileRecord& f, const std::string& dest) const override;

 private:
  const std::string take_dir_;
};

// The take folder a device log belongs to (`log_dir` itself, or the parent of its devicelog/);
// "" when there is none.
std::string TakeFolderOfLog(const std::string& log_dir);

}  // namespace duet
