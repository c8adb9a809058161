#pragma once
// A bounded ring with a monotonically increasing sequence per element, read by cursors.
// Overflow policy: drop-oldest. Readers that fall behind the oldest element learn how many they
// missed. Thread-safe: one mutex; items are shared_ptr so readers never copy payloads.

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

namespace duet {

template <typename T>
class SharedRing {
 public:
  explicit SharedRing(size_t capacity) : capacity_(capacity) {}

  void Push(std::shared_ptr<const T> item) {
    std::lock_guard<std::mutex> lock(mu_);
    items_.push_back(std::move(item));
    ++next_seq_;
    if (items_.size() > capacity_) {
      items_.pop_front();
      ++evicted_;
    }
  }

  // Items with sequence >= *cursor, oldest first; advances *cursor past them. Adds to *missed the
  // number of items evicted before this reader saw them.
  std::vector<std::shared_ptr<const T>> ReadFrom(uint64_t* cursor, uint64_t* missed) const {
    std::lock_guard<std::mutex> lock(mu_);
    const uint64_t oldest = next_seq_ - items_.size();
    if (*cursor < oldest) {
      if (missed != nullptr) *missed += oldest - *cursor;
      *cursor = oldest;
    }
    std::vector<std::shared_ptr<const T>> out;
    out.reserve(next_seq_ - *cursor);
    for (uint64_t s = *cursor; s < next_seq_; ++s) out.push_back(items_[s - oldest]);
    *cursor = next_seq_;
    return out;
  }

  // Sequence of the oldest element still held (a reader starting here gets the whole pre-roll).
  uint64_t oldest_seq() const {
    std::lock_guard<std::mutex> lock(mu_);
    return next_seq_ - items_.size();
  }
  uint64_t evicted() const {
    std::lock_guard<std::mutex> lock(mu_);
    return evicted_;
  }

 private:
  const size_t capacity_;
  mutable std::mutex mu_;
  std::deque<std::shared_ptr<const T>> items_;
  uint64_t next_seq_ = 0;
  uint64_t evicted_ = 0;
};

}  // namespace duet
