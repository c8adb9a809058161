#include "daemon/core/request_log.h"

#include "absl/strings/str_cat.h"

namespace duet {

absl::Status ValidateRequestId(const std::string& id) {
  if (id.empty() || id.size() > 128) return absl::InvalidArgumentError("a request id is 1-128 bytes");
  for (const char c : id) {
    if (c < 0x21 || c > 0x7e) return absl::InvalidArgumentError("a request id is printable ASCII without spaces");
  }
  return absl::OkStatus();
}

absl::StatusOr<TakeInfo> RequestLog::Run(const std::string& request_id, const std::string& command,
                                         const std::function<absl::StatusOr<TakeInfo>()>& fn) {
  if (request_id.empty()) return fn();
  if (absl::Status s = ValidateRequestId(request_id); !s.ok()) return s;
  std::shared_ptr<Entry> entry;
  {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      auto it = entries_.find(request_id);
      if (it == entries_.end()) break;
      std::shared_ptr<Entry> seen = it->second;
      if (seen->command != command) {
        return absl::InvalidArgumentError(
            absl::StrCat("request id '", request_id, "' was used for ", seen->command, ", not ", command));
      }
      if (seen->done) return seen->result;
      // The first run is still going (a start waiting for its devices): answer what it answers,
      // or run again if it ends with a result that is not kept.
      cv_.wait(lock, [&] { return seen->done || entries_.count(request_id) == 0; });
    }
    entry = std::make_shared<Entry>();
    entry->command = command;
    entries_[request_id] = entry;
    order_.push_back(request_id);
    while (order_.size() > capacity_) {
      auto old = entries_.find(order_.front());
      if (old != entries_.end()) {
        // One still running is dropped when it ends.
        if (old->second->done) {
          entries_.erase(old);
        } else {
          old->second->evicted = true;
        }
      }
      order_.pop_front();
    }
  }
  absl::StatusOr<TakeInfo> result = fn();
  {
    std::lock_guard<std::mutex> lock(mu_);
    const absl::StatusCode code = result.status().code();
    if (code == absl::StatusCode::kUnavailable || code == absl::StatusCode::kDeadlineExceeded || entry->evicted) {
      if (auto it = entries_.find(request_id); it != entries_.end() && it->second == entry) entries_.erase(it);
    } else {
      entry->result = result;
    }
    entry->done = true;
  }
  cv_.notify_all();
  return result;
}

size_t RequestLog::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return entries_.size();
}

}  // namespace duet
