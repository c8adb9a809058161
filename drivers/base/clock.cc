#include "duet/base/clock.h"

namespace duet {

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

}  // namespace duet
