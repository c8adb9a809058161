#pragma once
// The one internal clock domain: int64 nanoseconds of CLOCK_MONOTONIC, behind an interface so
// that tests and the simulated studio can inject their own time.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace duet {

using MonoNs = int64_t;  // nanoseconds on the monotonic clock
inline constexpr int64_t kNsPerSecond = 1'000'000'000;
inline constexpr int64_t kNsPerMs = 1'000'000;

// Thread-safe. Implementations must be monotonic.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual MonoNs Now() const = 0;
  // Blocks until Now() >= deadline or `stop` is notified through `cv` (whose predicate the
  // caller checks). Returns with `lock` held.
  virtual void WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                         MonoNs deadline) const = 0;
};

// CLOCK_MONOTONIC (std::chrono::steady_clock on Linux).
class SystemClock final : public Clock {
 public:
  MonoNs Now() const override;
  void WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                 MonoNs deadline) const override;
  static SystemClock* Get();
};

// A clock that only moves when told; for unit tests of timing logic.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(MonoNs start = 0) : now_(start) {}
  MonoNs Now() const override;
  void WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                 MonoNs deadline) const override;
  void Advance(int64_t ns);
  void Set(MonoNs t);

 private:
  mutable std::mutex mu_;
  MonoNs now_;
};

}  // namespace duet
