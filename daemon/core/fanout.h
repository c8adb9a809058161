#pragma once
// Fan-out to live watchers that never blocks the publisher: each subscriber has its own bounded
// queue, drop-oldest, and learns how many it missed. A subscriber whose queue has stayed full
// for longer than `slow_limit_ns` (a client that cannot keep up, or has stopped reading) is
// ended: it sees `ended()` and its queue is dropped, so it holds no more memory. The publisher
// only appends and signals; whoever serves the subscriber (a gRPC reactor) pops on its own
// thread when told something is there.

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "duet/base/clock.h"

namespace duet {

template <typename T>
class FanOut {
 public:
  class Subscription {
   public:
    // The oldest queued item, with how many were dropped before it since the last pop.
    std::optional<T> Pop(uint64_t* dropped_before) {
      std::lock_guard<std::mutex> lock(mu_);
      if (queue_.empty()) return std::nullopt;
      T item = std::move(queue_.front());
      queue_.pop_front();
      if (dropped_before != nullptr) *dropped_before = dropped_since_pop_;
      dropped_since_pop_ = 0;
      full_since_ns_ = 0;
      return item;
    }
    bool ended() const {
      std::lock_guard<std::mutex> lock(mu_);
      return ended_;
    }
    uint64_t dropped() const {
      std::lock_guard<std::mutex> lock(mu_);
      return dropped_total_;
    }
    size_t queued() const {
      std::lock_guard<std::mutex> lock(mu_);
      return queue_.size();
    }

   private:
    friend class FanOut;
    Subscription(size_t capacity, std::function<void()> notify) : capacity_(capacity), notify_(std::move(notify)) {}
    // Appends; false when this subscriber has been ended (now or before).
    bool Offer(const T& item, MonoNs now, int64_t slow_limit_ns, bool* ended_now) {
      bool just_ended = false;
      {
        std::unique_lock<std::mutex> lock(mu_);
        if (ended_) {
          // Still told, so whoever serves it can give up on a write the client never takes.
          lock.unlock();
          if (notify_) notify_();
          return false;
        }
        if (queue_.size() >= capacity_) {
          queue_.pop_front();
          ++dropped_since_pop_;
          ++dropped_total_;
          if (full_since_ns_ == 0) full_since_ns_ = now;
          if (now - full_since_ns_ > slow_limit_ns) {
            ended_ = true;
            queue_.clear();
            just_ended = true;
          }
        }
        if (!ended_) queue_.push_back(item);
      }
      *ended_now = just_ended;
      if (notify_) notify_();
      return true;
    }

    const size_t capacity_;
    const std::function<void()> notify_;
    mutable std::mutex mu_;
    std::deque<T> queue_;
    uint64_t dropped_since_pop_ = 0, dropped_total_ = 0;
    MonoNs full_since_ns_ = 0;  // when the queue last became full without a pop since
    bool ended_ = false;
  };

  FanOut(const Clock* clock, int64_t slow_limit_ns) : clock_(clock), slow_limit_ns_(slow_limit_ns) {}

  // `notify` is called (on the publisher's thread, without the hub's lock) after each item is
  // queued for this subscriber, and on every publish once it is ended; it must not block.
  std::shared_ptr<Subscription> Subscribe(size_t capacity, std::function<void()> notify = nullptr) {
    std::shared_ptr<Subscription> s(new Subscription(capacity, std::move(notify)));
    std::lock_guard<std::mutex> lock(mu_);
    subs_.push_back(s);
    return s;
  }
  // After it returns, `notify` of `s` is no longer called.
  void Unsubscribe(const std::shared_ptr<Subscription>& s) {
    std::lock_guard<std::mutex> publish(publish_mu_);
    std::lock_guard<std::mutex> lock(mu_);
    std::erase(subs_, s);
  }
  const Clock* clock() const { return clock_; }
  int64_t slow_limit_ns() const { return slow_limit_ns_; }
  // Subscribers ended for being too slow, since the hub was made.
  uint64_t ended_total() const { return ended_total_.load(std::memory_order_relaxed); }
  size_t subscribers() const {
    std::lock_guard<std::mutex> lock(mu_);
    return subs_.size();
  }

  void Publish(const T& item) {
    // One publish at a time, and never while a subscriber is being removed: a notify never
    // runs after Unsubscribe returned.
    std::lock_guard<std::mutex> publish(publish_mu_);
    std::vector<std::shared_ptr<Subscription>> subs;
    {
      std::lock_guard<std::mutex> lock(mu_);
      subs = subs_;
    }
    const MonoNs now = clock_->Now();
    for (const auto& s : subs) {
      bool ended_now = false;
      (void)s->Offer(item, now, slow_limit_ns_, &ended_now);
      if (ended_now) ended_total_.fetch_add(1, std::memory_order_relaxed);
    }
  }

 private:
  const Clock* clock_;
  const int64_t slow_limit_ns_;
  std::mutex publish_mu_;
  mutable std::mutex mu_;
  std::vector<std::shared_ptr<Subscription>> subs_;
  std::atomic<uint64_t> ended_total_{0};
};

}  // namespace duet
