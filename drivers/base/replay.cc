#include "duet/drivers/replay.h"

namespace duet {

void ReplayFeeder::Start(const Clock* clock, const DeviceReplay* replay, Handler handle) {
  Stop();
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = false;
    fed_ = 0;
  }
  clock_ = clock;
  if (replay == nullptr || replay->records().empty()) return;
  thread_ = StartClockThread(clock, [this, replay, handle = std::move(handle)] { Run(replay, handle); });
}

void ReplayFeeder::Stop() {
  if (clock_ == nullptr) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  clock_->NotifyAll(cv_);
  if (thread_.joinable()) thread_.join();
}

size_t ReplayFeeder::fed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return fed_;
}

void ReplayFeeder::Run(const DeviceReplay* replay, Handler handle) {
  for (const ReplayRecord& r : replay->records()) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      // A record is handed over at its arrival, never before: what the live seam saw by then is
      // what the replayed one has seen.
      WaitUntilOr(*clock_, lock, cv_, r.arrival_ns, [this] { return stop_; });
      if (stop_) return;
    }
    handle(r);
    std::lock_guard<std::mutex> lock(mu_);
    ++fed_;
  }
}

}  // namespace duet
