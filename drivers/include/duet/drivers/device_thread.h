#pragma once
// The capture thread of a hardware backend, and the pacing of its re-opens. The thread's body
// loops until stopping(); its reads time out within a few hundred ms, and SleepFor() wakes at
// once on Stop(). Joined in Stop() and in the destructor.

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <utility>
#include <mutex>
#include <thread>

#include "duet/base/clock.h"

namespace duet {

class DeviceThread {
 public:
  DeviceThread() = default;
  ~DeviceThread() { Stop(); }
  DeviceThread(const DeviceThread&) = delete;
  DeviceThread& operator=(const DeviceThread&) = delete;

  // `body` may be move-only (it usually owns the opened device). With `clock`, the thread is one
  // of the clock's (StartClockThread): a replayed device, whose reads wait on virtual time.
  template <typename Body>
  void Start(Body&& body, const Clock* clock = nullptr) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = false;
    }
    thread_ = clock != nullptr ? StartClockThread(clock, std::forward<Body>(body)) : std::thread(std::forward<Body>(body));
  }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  bool stopping() const {
    std::lock_guard<std::mutex> lock(mu_);
    return stop_;
  }
  // Sleeps `ms` or until Stop() or Wake(); false once stopping.
  bool SleepFor(int ms) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, std::chrono::milliseconds(ms), [this] { return stop_ || wake_; });
    wake_ = false;
    return !stop_;
  }
  // Ends the current (or next) SleepFor early: something the thread waits for happened (a
  // device came back).
  void Wake() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      wake_ = true;
    }
    cv_.notify_all();
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  bool wake_ = false;
  std::thread thread_;
};

// Waits between re-open attempts of a device that went away: 100 ms, doubling up to 2 s.
// Thread-compatible.
class ReopenBackoff {
 public:
  // The wait before the next attempt; each call doubles the one after.
  int NextMs() {
    const int ms = ms_;
    ms_ = std::min(ms_ * 2, kMaxMs);
    return ms;
  }
  void Reset() { ms_ = kFirstMs; }

 private:
  static constexpr int kFirstMs = 100;
  static constexpr int kMaxMs = 2000;
  int ms_ = kFirstMs;
};

}  // namespace duet
