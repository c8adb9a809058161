#pragma once
// Take state changes and device faults, fanned out to any number of watchers. Each watcher has
// a bounded queue (drop-oldest) with a drop counter, so a slow console never stalls the core.

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "daemon/core/take.h"
#include "duet/base/clock.h"

namespace duet {

struct StudioEvent {
  enum class Type { kTakeChanged = 1, kDeviceFault = 2, kTimecode = 3, kLiveMic = 4 };
  Type type = Type::kTakeChanged;
  MonoNs monotonic_ns = 0;
  TakeInfo take;               // kTakeChanged
  std::string device_id;       // kDeviceFault
  std::string detail;
  std::string timecode_type;   // kTimecode: HouseClockEventName()
  int64_t house_frame = 0;     // kTimecode, kLiveMic
  std::string actor;           // kLiveMic
  std::string mic;             // kLiveMic: the live mic from house_frame on
  bool lost = false;
  // kDeviceFault: the device's health from this event on (lost agrees with it).
  enum class Health { kOk = 1, kDegraded = 2, kLost = 3 };
  Health health = Health::kOk;
};

// Thread-safe.
class EventBus {
 public:
  class Subscription {
   public:
    // With `clock`, Next() waits on it (a watcher that takes part in a replay's virtual time);
    // without, on the system's.
    explicit Subscription(size_t capacity, const Clock* clock = nullptr) : capacity_(capacity), clock_(clock) {}
    // Waits up to `timeout_ms`; nullopt on timeout or once closed and drained.
    std::optional<StudioEvent> Next(int timeout_ms, uint64_t* dropped_before);
    bool closed() const;

   private:
    friend class EventBus;
    void Offer(const StudioEvent& e);
    void Close();
    const size_t capacity_;
    const Clock* const clock_;
    mutable std::mutex mu_;
    std::condition_variable cv_;
    std::deque<StudioEvent> queue_;
    uint64_t dropped_ = 0;
    bool closed_ = false;
  };

  std::shared_ptr<Subscription> Subscribe(size_t capacity = 256, const Clock* clock = nullptr);
  void Publish(const StudioEvent& e);
  // Ends one subscription: its Next() drains what is queued, then returns nullopt.
  void Unsubscribe(const std::shared_ptr<Subscription>& sub);
  // Wakes and ends every subscription (daemon shutdown).
  void CloseAll();

 private:
  std::mutex mu_;
  std::vector<std::weak_ptr<Subscription>> subs_;
};

}  // namespace duet
