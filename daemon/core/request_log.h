#pragma once
// Idempotent commands for automation. A command that carries a request id runs once: a repeat
// with the same id answers what the first run answered (waiting for it while it still runs)
// instead of failing ("no take is armed") or acting twice. A refusal that changed nothing and
// may pass later (UNAVAILABLE: no house lock; DEADLINE_EXCEEDED: devices not ready in time) is
// not kept, so a retry under the same id tries again. An id reused for another command is
// INVALID_ARGUMENT. The log keeps the last `capacity` ids, in memory only: a restarted daemon
// has forgotten them.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/core/take.h"

namespace duet {

// OK for an id a client may send: 1-128 printable ASCII bytes; INVALID_ARGUMENT otherwise.
absl::Status ValidateRequestId(const std::string& id);

// Thread-safe.
class RequestLog {
 public:
  explicit RequestLog(size_t capacity = 256) : capacity_(capacity) {}

  // Runs `fn` for a new (or empty) `request_id`; for a known one, returns the first run's result.
  // `command` names the command ("arm", "start", "stop").
  absl::StatusOr<TakeInfo> Run(const std::string& request_id, const std::string& command,
                               const std::function<absl::StatusOr<TakeInfo>()>& fn);

  // Runs kept so far (for tests and the daemon's log).
  size_t size() const;

 private:
  struct Entry {
    std::string command;
    bool done = false;
    bool evicted = false;  // pushed out of `order_` while running: forgotten when it ends
    absl::StatusOr<TakeInfo> result = absl::UnknownError("not run");
  };

  const size_t capacity_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Entry>> entries_ ABSL_GUARDED_BY(mu_);
  std::deque<std::string> order_ ABSL_GUARDED_BY(mu_);  // oldest first
};

}  // namespace duet
