#include "duet/base/clock.h"

#include <algorithm>

namespace duet {

void SleepUntil(const Clock& clock, MonoNs deadline) {
  std::mutex mu;
  std::condition_variable cv;
  std::unique_lock<std::mutex> lock(mu);
  while (clock.Now() < deadline) clock.WaitUntil(lock, cv, deadline);
}

int64_t Clock::UtcNs() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

MonoNs SystemClock::Now() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void SystemClock::WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                            MonoNs deadline) const {
  cv.wait_until(lock, std::chrono::steady_clock::time_point(std::chrono::nanoseconds(deadline)));
}

SystemClock* SystemClock::Get() {
  static SystemClock clock;
  return &clock;
}

MonoNs ManualClock::Now() const {
  std::lock_guard<std::mutex> lock(mu_);
  return now_;
}

void ManualClock::WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                            MonoNs deadline) const {
  // Time moves only through Advance/Set; yield briefly so a test thread can move it.
  if (Now() < deadline) cv.wait_for(lock, std::chrono::milliseconds(1));
}

void ManualClock::Advance(int64_t ns) {
  std::lock_guard<std::mutex> lock(mu_);
  now_ += ns;
}

void ManualClock::Set(MonoNs t) {
  std::lock_guard<std::mutex> lock(mu_);
  if (t > now_) now_ = t;
}

thread_local int participant_depth = 0;  // Participants this thread holds (of any VirtualClock)

VirtualClock::Participant::Participant(const VirtualClock* clock) : clock_(clock) {
  std::lock_guard<std::mutex> g(clock_->mu_);
  ++clock_->participants_;
  ++participant_depth;
}

VirtualClock::Participant::~Participant() {
  std::lock_guard<std::mutex> g(clock_->mu_);
  --clock_->participants_;
  --participant_depth;
  clock_->MaybeAdvanceLocked();
}

void VirtualClock::ThreadStarting() const {
  std::lock_guard<std::mutex> g(mu_);
  ++participants_;
}

void VirtualClock::ThreadBegins() const { ++participant_depth; }

void VirtualClock::ThreadEnds() const {
  std::lock_guard<std::mutex> g(mu_);
  --participants_;
  --participant_depth;
  MaybeAdvanceLocked();
}

int VirtualClock::participants() const {
  std::lock_guard<std::mutex> g(mu_);
  return participants_;
}

int VirtualClock::waiting() const {
  std::lock_guard<std::mutex> g(mu_);
  return participants_waiting_;
}

void VirtualClock::WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                             MonoNs deadline) const {
  std::unique_lock<std::mutex> g(mu_);  // the caller's lock first, then ours: one order everywhere
  if (Now() >= deadline) return;
  Waiter w{deadline, &cv, participant_depth > 0};
  waiters_.push_back(&w);
  if (w.participant) ++participants_waiting_;
  MaybeAdvanceLocked();
  // The caller's lock is given up while waiting, as a condition variable's wait would.
  lock.unlock();
  wake_.wait(g, [&] { return w.woken; });
  std::erase(waiters_, &w);
  g.unlock();
  lock.lock();
}

void VirtualClock::NotifyAll(std::condition_variable& cv) const {
  std::lock_guard<std::mutex> g(mu_);
  bool any = false;
  for (Waiter* w : waiters_) {
    if (w->cv != &cv || w->woken) continue;
    w->woken = true;
    if (w->participant) --participants_waiting_;
    any = true;
  }
  if (any) wake_.notify_all();
  cv.notify_all();  // anyone waiting on it directly
}

void VirtualClock::MaybeAdvanceLocked() const {
  if (participants_ == 0 || participants_waiting_ < participants_) return;
  MonoNs next = INT64_MAX;
  for (const Waiter* w : waiters_) {
    if (!w->woken) next = std::min(next, w->deadline);
  }
  if (next == INT64_MAX) return;
  if (next > Now()) now_.store(next, std::memory_order_release);
  bool any = false;
  for (Waiter* w : waiters_) {
    if (w->woken || w->deadline > next) continue;
    w->woken = true;
    if (w->participant) --participants_waiting_;
    any = true;
  }
  if (any) wake_.notify_all();
}

}  // namespace duet
