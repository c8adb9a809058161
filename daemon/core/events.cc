#include "daemon/core/events.h"

#include <algorithm>

#include <chrono>

namespace duet {

std::optional<StudioEvent> EventBus::Subscription::Next(int timeout_ms, uint64_t* dropped_before) {
  std::unique_lock<std::mutex> lock(mu_);
  auto ready = [&] { return !queue_.empty() || closed_; };
  if (clock_ != nullptr) {
    WaitUntilOr(*clock_, lock, cv_, clock_->Now() + static_cast<MonoNs>(timeout_ms) * kNsPerMs, ready);
  } else {
    cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), ready);
  }
  if (queue_.empty()) return std::nullopt;
  StudioEvent e = std::move(queue_.front());
  queue_.pop_front();
  if (dropped_before != nullptr) *dropped_before = dropped_;
  dropped_ = 0;
  return e;
}

bool EventBus::Subscription::closed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return closed_;
}

void EventBus::Subscription::Offer(const StudioEvent& e) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return;
    queue_.push_back(e);
    if (queue_.size() > capacity_) {
      queue_.pop_front();
      ++dropped_;
    }
  }
  if (clock_ != nullptr) {
    clock_->NotifyAll(cv_);
  } else {
    cv_.notify_one();
  }
}

void EventBus::Subscription::Close() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
  }
  if (clock_ != nullptr) clock_->NotifyAll(cv_);
  cv_.notify_all();
}

std::shared_ptr<EventBus::Subscription> EventBus::Subscribe(size_t capacity, const Clock* clock) {
  auto s = std::make_shared<Subscription>(capacity, clock);
  std::lock_guard<std::mutex> lock(mu_);
  subs_.push_back(s);
  return s;
}

void EventBus::Publish(const StudioEvent& e) {
  std::vector<std::shared_ptr<Subscription>> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (auto it = subs_.begin(); it != subs_.end();) {
      if (auto s = it->lock()) {
        live.push_back(std::move(s));
        ++it;
      } else {
        it = subs_.erase(it);
      }
    }
  }
  for (auto& s : live) s->Offer(e);
}

void EventBus::Unsubscribe(const std::shared_ptr<Subscription>& sub) {
  if (sub == nullptr) return;
  sub->Close();
  std::lock_guard<std::mutex> lock(mu_);
  subs_.erase(std::remove_if(subs_.begin(), subs_.end(),
                             [&](const std::weak_ptr<Subscription>& w) {
                               auto s = w.lock();
                               return s == nullptr || s == sub;
                             }),
              subs_.end());
}

void EventBus::CloseAll() {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& w : subs_) {
    if (auto s = w.lock()) s->Close();
  }
}

}  // namespace duet
