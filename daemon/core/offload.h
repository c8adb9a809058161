#pragma once
// Offload: copies of finished takes on other disks (`offload.targets`: a mounted NAS, a second
// disk), made in the background on one thread at idle I/O priority and under a bandwidth cap.
//
// A take goes to `<target>/<day>/<take>/`, the same place it has under the take root. Each file
// is written beside its name (`<name>.duet-part`, appended to where an earlier try stopped),
// fsynced, dropped from the page cache and read back; it counts only when what was read back has
// the SHA-256 of what was read from the source, and then it is renamed into place. take.json
// goes last, so a folder on the target with a take.json is a whole take; the copy must then
// pass VerifyBundle (every file against take.json's SHA-256s) before the take is "verified" on
// that target. What a target holds is recorded on the target itself,
// `<target>/.duet-offload/<day>/<take>.json`, after each file: a restart, a crash or a target
// pulled mid-copy resumes where the copy stopped, and a file changed on the target since is found
// by a check (`take offload ID --check`, and before retention frees the local copy).
//
// Nothing here decides which takes to copy or free: the studio does (studio_offload.cc) with
// FreeableTakes below.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/core/take.h"
#include "duet/base/clock.h"

namespace duet {

inline constexpr char kOffloadRecordDir[] = ".duet-offload";
inline constexpr char kOffloadPartSuffix[] = ".duet-part";
// Left in a take folder whose local copy retention freed: the copies it was freed on.
inline constexpr char kReleasedFile[] = "released.json";
// The catalog's offload row for the local copy ("released" once freed).
inline constexpr char kLocalTarget[] = "local";

struct OffloadOptions {
  std::vector<std::string> targets;  // absolute folders that must exist (a mount point, a disk)
  double max_bytes_per_s = 50e6;     // every byte read or written by the copies; 0: no cap
  double retry_min_s = 1;            // a failed copy is tried again after this, doubling
  double retry_max_s = 60;           // up to this
  size_t chunk_bytes = size_t{1} << 20;
  bool idle_io = true;               // the copying thread runs in the idle I/O class, nice 19
};

// What a target holds of one take (`<target>/.duet-offload/<day>/<take>.json`).
struct OffloadRecord {
  struct File {
    std::string path;  // relative to the take folder, "audio/A_main.wav"
    int64_t bytes = 0;
    std::string sha256;           // of the whole file, as read back from the target
    int64_t source_mtime_ns = 0;  // the source file's, when it was copied
    bool operator==(const File&) const = default;
  };
  std::string take_id;
  std::vector<File> files;
  bool verified = false;        // every file copied and the copy passed VerifyBundle
  std::string manifest_sha256;  // of the take.json the verification held the copy to
  std::string verified_utc;
  std::string problem;          // the last failure, "" when none
};

std::string OffloadCopyDir(const std::string& target, const std::string& take_id);
std::string OffloadRecordPath(const std::string& target, const std::string& take_id);
// nullopt when the target holds no record of the take; DATA_LOSS for one that is no record.
absl::StatusOr<std::optional<OffloadRecord>> ReadOffloadRecord(const std::string& target, const std::string& take_id);
// Whether `record` vouches for the take whose take.json has SHA-256 `manifest_sha256` now.
bool OffloadCurrent(const std::optional<OffloadRecord>& record, const std::string& manifest_sha256);

// Paces bytes to a rate (a token bucket with a tenth of a second of burst). Thread-safe.
class ByteThrottle {
 public:
  ByteThrottle(const Clock* clock, double bytes_per_s) : clock_(clock), rate_(bytes_per_s) {}
  // Waits until `bytes` may move; false when `cancel` was set meanwhile.
  bool Take(int64_t bytes, const std::atomic<bool>* cancel);

 private:
  const Clock* clock_;
  const double rate_;
  std::mutex mu_;
  MonoNs next_ ABSL_GUARDED_BY(mu_) = 0;  // when the bytes taken so far are paid for
};

struct CopyTakeOptions {
  bool check = false;  // re-read every file already on the target (else: sizes and times)
  ByteThrottle* throttle = nullptr;
  size_t chunk_bytes = size_t{1} << 20;
  const std::atomic<bool>* cancel = nullptr;
  const Clock* clock = nullptr;  // for the record's verified_utc (null: the system's)
  std::function<void(int64_t done, int64_t total)> progress;
};

// Copies the take `take_id` at `bundle_dir` to `target` (the job an Offloader runs). Returns the
// record it left, verified or not; an error for a copy that could not go on (the target gone, a
// write failing, cancelled), with the record as far as it got on the target. `findings` gets
// what it found on the target and repaired (a file changed, a part left by a crash).
absl::StatusOr<OffloadRecord> CopyTakeTo(const std::string& bundle_dir, const std::string& take_id,
                                         const std::string& target, const CopyTakeOptions& options,
                                         std::vector<std::string>* findings);

// The background copier. Thread-safe.
class Offloader {
 public:
  // Hears every change of a take's status on a target, on the copying thread.
  using Listener = std::function<void(const std::string& take_id, const OffloadStatus& status)>;
  // `when_idle` (may be empty) runs on the copying thread each time the queue has drained, once
  // at the start and once a minute while idle (retention's turn).
  Offloader(OffloadOptions options, const Clock* clock, Listener listener, std::function<void()> when_idle = {});
  ~Offloader();  // stops the copy in flight (its part stays, resumed by the next try)
  Offloader(const Offloader&) = delete;
  Offloader& operator=(const Offloader&) = delete;

  const OffloadOptions& options() const { return options_; }
  // Copies take `take_id` (at `bundle_dir`) to every target; a take already queued is not queued
  // twice (a `check` asked for is kept). A failed copy stays queued and is tried again later.
  void Queue(const std::string& take_id, const std::string& bundle_dir, bool check);
  // What this run knows of the take per target (nothing for a take it has not seen).
  std::vector<OffloadStatus> StatusOf(const std::string& take_id) const;
  // Takes queued or being copied.
  size_t Pending() const;
  // Blocks until nothing is queued or copying, or `timeout_ms` passed; false then.
  bool WaitIdle(int timeout_ms) const;

 private:
  struct Job {
    std::string take_id, bundle_dir, target;
    bool check = false;
    int attempts = 0;
    MonoNs not_before = 0;
  };
  void Run();
  void Set(const std::string& take_id, OffloadStatus status);

  const OffloadOptions options_;
  const Clock* clock_;
  const Listener listener_;
  const std::function<void()> when_idle_;
  ByteThrottle throttle_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::deque<Job> jobs_ ABSL_GUARDED_BY(mu_);
  // (take, target) of every job in jobs_: a queue of thousands at start stays linear.
  std::set<std::pair<std::string, std::string>> queued_ ABSL_GUARDED_BY(mu_);
  bool busy_ ABSL_GUARDED_BY(mu_) = false;
  bool idle_due_ ABSL_GUARDED_BY(mu_) = true;  // when_idle_ has not run since the last copy
  MonoNs last_idle_ ABSL_GUARDED_BY(mu_) = 0;
  std::map<std::string, std::map<std::string, OffloadStatus>> status_ ABSL_GUARDED_BY(mu_);  // take -> target ->
  std::thread worker_;
};

// Retention (`offload.free_below_gb`): which local copies may go to bring the take root's free
// space back above `free_below_bytes`. A candidate is a finished take verified on every target.
struct FreeCandidate {
  std::string take_id, session;  // session: its day, "2026-12-24"
  std::string list_order;        // oldest first
  int64_t bytes = 0;
  bool verified_everywhere = false;
};
// Oldest first, never the session `current_session`, only takes verified on every target, until
// the freed bytes bring `free_bytes` to `free_below_bytes` or more. Empty when free space is enough.
std::vector<std::string> FreeableTakes(std::vector<FreeCandidate> candidates, int64_t free_bytes,
                                       int64_t free_below_bytes, const std::string& current_session);

}  // namespace duet
