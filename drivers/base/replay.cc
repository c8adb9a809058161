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
  if (replay == nullptr || replay->size() == 0) return;
  cursor_ = replay->Read();
  thread_ = StartClockThread(clock, [this, handle = std::move(handle)] { Run(handle); });
}

void ReplayFeeder::Stop() {
  if (clock_ == nullptr) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  clock_->NotifyAll(cv_);
  if (thread_.joinable()) thread_.join();
  cursor_.reset();
}

size_t ReplayFeeder::fed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return fed_;
}

void ReplayFeeder::Run(Handler handle) {
  while (const ReplayRecord* r = cursor_->Peek()) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      // A record is handed over at its arrival, never before: what the live seam saw by then is
      // what the replayed one has seen.
      WaitUntilOr(*clock_, lock, cv_, r->arrival_ns, [this] { return stop_; });
      if (stop_) return;
    }
    handle(*r);
    cursor_->Next();
    std::lock_guard<std::mutex> lock(mu_);
    ++fed_;
  }
}

namespace {

class MemoryCursor final : public ReplayCursor {
 public:
  explicit MemoryCursor(const std::vector<ReplayRecord>* records) : records_(records) {}
  const ReplayRecord* Peek(size_t ahead) override {
    return next_ + ahead < records_->size() ? &(*records_)[next_ + ahead] : nullptr;
  }
  void Next() override {
    if (next_ < records_->size()) ++next_;
  }

 private:
  const std::vector<ReplayRecord>* records_;
  size_t next_ = 0;
};

}  // namespace

std::unique_ptr<ReplayCursor> MemoryReplay::Read() const { return std::make_unique<MemoryCursor>(&records_); }

}  // namespace duet
