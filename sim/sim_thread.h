#pragma once
// A device thread that sleeps on the injected clock and can be woken to stop; joined in its
// destructor.

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "duet/base/clock.h"

namespace duet::sim {

class SimThread {
 public:
  explicit SimThread(const Clock* clock) : clock_(clock) {}
  ~SimThread() { Stop(); }
  SimThread(const SimThread&) = delete;
  SimThread& operator=(const SimThread&) = delete;

  // `body` runs on the new thread; it calls SleepUntil() between events and returns when that
  // says false.
  void Start(std::function<void()> body) {
    stop_ = false;
    thread_ = std::thread(std::move(body));
  }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  // False once Stop() was called.
  bool SleepUntil(MonoNs deadline) {
    std::unique_lock<std::mutex> lock(mu_);
    while (!stop_ && clock_->Now() < deadline) clock_->WaitUntil(lock, cv_, deadline);
    return !stop_;
  }

 private:
  const Clock* clock_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace duet::sim
