#pragma once
// A take's identity and lifecycle state, as the core and its callers see it.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "daemon/core/manifest.h"

namespace duet {

// Idle -> Armed -> Recording -> Stopping -> Finalizing -> Complete, plus Failed and Aborted.
enum class TakeState {
  kIdle = 1,
  kArmed,
  kRecording,
  kStopping,
  kFinalizing,
  kComplete,
  kFailed,
  kAborted,
  kRecovered,  // found unfinished after a daemon restart and closed by recovery
};

const char* TakeStateName(TakeState s);
std::optional<TakeState> TakeStateFromName(const std::string& name);
bool IsTerminal(TakeState s);

// Whether a device can record a take now, and why not (daemon/core/readiness.h decides).
struct DeviceReadiness {
  std::string device_id;
  bool ready = false;
  std::string reason;  // "A/color: clock fit settling (5 of 16 points)"; "" when ready
};

// A take's copy on one offload target (daemon/core/offload.h).
struct OffloadStatus {
  std::string target;
  std::string state;   // "pending", "copying", "verified", "failed" (tried again later)
  std::string detail;  // why it failed, what a check found ("changed on the target: ...")
  int64_t bytes_done = 0, bytes_total = 0;
  std::string updated_utc;
  bool operator==(const OffloadStatus&) const = default;
};

struct TakeInfo {
  std::string id;            // "<session-date>/<slate>_<NNN>"
  std::string slate;
  int take_number = 0;
  TakeState state = TakeState::kIdle;
  std::optional<int64_t> start_frame;  // house frames since midnight, inclusive
  std::optional<int64_t> stop_frame;   // exclusive
  std::string path;          // absolute bundle folder
  std::string failure;
  std::map<std::string, std::string> scenario;
  std::string notes;
  // In an arm's reply: the devices that were not ready to record when it was armed.
  std::vector<DeviceReadiness> not_ready;
  // From the start frame on: where each device's data actually began (also in take.json).
  std::vector<DeviceStartRecord> device_starts;
  // In a take list: when it started (else was armed), ISO 8601 UTC; the list's order.
  std::string list_order;
  // The shoot: the shot it was armed on, the operator's select ("good", "ng", "hold"), why it
  // stopped when not asked to ("low_disk"); from the catalog: its files' bytes, its length and
  // its last verification ("ok" or the first problem, "" when never verified).
  std::string shot;
  std::string select;
  std::string stop_reason;
  int64_t bytes = 0;
  double length_s = 0;
  std::string verify;
  double planned_s = 0;  // how long its shot plans it (0: not planned), for the disk guard
  // Its copies on the offload targets, in the config's order, and whether retention freed the
  // local copy (then only take.json and released.json are left under the root).
  std::vector<OffloadStatus> offload;
  bool released = false;
};

// OK for a slate usable as part of a folder name: 1-64 bytes of [A-Za-z0-9_.-] and spaces, not
// starting with '.' or a space; INVALID_ARGUMENT naming the problem otherwise.
absl::Status ValidateSlate(const std::string& slate);

// Take numbers run 1-9999 per slate and session day, written with at least three digits
// (`take_007`, `take_1000`): the one rule arm, the take id check and the folder scan share.
inline constexpr int kMaxTakeNumber = 9999;
std::string TakeFolderName(const std::string& slate, int number);
// The take number of a folder named `<slate>_<NNN>` as TakeFolderName writes it; nullopt for any
// other name (another slate, `_0007`, `_10000`).
std::optional<int> TakeNumberOfFolder(const std::string& folder, const std::string& slate);
// OK for "YYYY-MM-DD/<slate>_<NNN>" with a valid slate and number; INVALID_ARGUMENT otherwise.
absl::Status ValidateTakeId(const std::string& id);

// The config's `take_name`: how a take's folder is named from its slate, its shot and its
// scenario keys, with its number (`{take}`, or `{take:03}` for at least three digits), e.g.
// "{shot}_{emotion}_{take:03}" -> "s051_anger_002". The default, "{slate}_{take:03}", names
// folders as TakeFolderName does. Literal text is held to a slate's characters; a rendered name
// must be a safe slate (ValidateSlate), so no field value can reach outside the day's folder.
class TakeNameTemplate {
 public:
  static constexpr const char* kDefault = "{slate}_{take:03}";
  // INVALID_ARGUMENT for no `{take}` or two, an unclosed brace, a field name that is not
  // [a-z0-9_], a width other than `:0N` (N 1-4), or literal text a slate may not hold.
  static absl::StatusOr<TakeNameTemplate> Parse(const std::string& text);
  static const TakeNameTemplate& Default();

  // The folder name of take `number` from `fields` (slate, shot, scenario keys). INVALID_ARGUMENT
  // naming the field that is missing, empty or unsafe.
  absl::StatusOr<std::string> Render(const std::map<std::string, std::string>& fields, int number) const;
  // The take number of `folder` when it is this template's name for `fields`; nullopt otherwise.
  std::optional<int> NumberOf(const std::string& folder, const std::map<std::string, std::string>& fields) const;
  // Whether `name` is a name this template makes for some field values.
  bool Matches(const std::string& name) const;
  const std::string& text() const { return text_; }

 private:
  struct Part {
    bool field = false;
    std::string text;  // the literal, or the field's name ("take" for the number)
  };
  std::string text_;
  std::vector<Part> parts_;
  int width_ = 3;  // the number's least digits
};

}  // namespace duet
