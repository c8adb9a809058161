#pragma once
// The one internal clock domain: int64 nanoseconds of CLOCK_MONOTONIC, behind an interface so
// that tests and the simulated studio can inject their own time.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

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
  // Wakes whoever waits on `cv` in WaitUntil. Code that waits through a clock notifies through it
  // too, so that a virtual clock knows the woken threads run again before it moves time.
  virtual void NotifyAll(std::condition_variable& cv) const { cv.notify_all(); }
  // Wall time, ns since the Unix epoch, for metadata only (take dates, BWF origination): never
  // for timing. A virtual clock carries the wall time of the run it replays.
  virtual int64_t UtcNs() const;

  // Threads that wait on the clock, for clocks that must know them (VirtualClock; a no-op
  // elsewhere). Use StartClockThread rather than these.
  // In the starting thread, before the new one exists: time waits for it from now on.
  virtual void ThreadStarting() const {}
  // First and last thing in the new thread.
  virtual void ThreadBegins() const {}
  virtual void ThreadEnds() const {}
};

// A thread running `body` that `clock` knows of from before it starts (so a virtual clock does
// not move past the new thread's first wait).
template <typename Body>
std::thread StartClockThread(const Clock* clock, Body body) {
  clock->ThreadStarting();
  return std::thread([clock, body = std::move(body)]() mutable {
    clock->ThreadBegins();
    struct End {
      const Clock* c;
      ~End() { c->ThreadEnds(); }
    } end{clock};
    body();
  });
}

// Waits on `clock` until `pred()` holds (true) or `deadline` passes (false); `lock` held around
// each check, as std::condition_variable::wait_until with a predicate.
template <typename Pred>
bool WaitUntilOr(const Clock& clock, std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                 MonoNs deadline, Pred pred) {
  while (!pred()) {
    if (clock.Now() >= deadline) return false;
    clock.WaitUntil(lock, cv, deadline);
  }
  return true;
}

// Sleeps on `clock` until `deadline`.
void SleepUntil(const Clock& clock, MonoNs deadline);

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

// Virtual time for replay: it moves only when every participating thread is waiting in
// WaitUntil, and then straight to the earliest deadline any of them waits for, so a replay runs as
// fast as the CPU allows and the order of its events does not depend on the machine's load.
//
// The rules for code that runs on it: each thread that takes part holds a Participant while it
// runs; it waits only through WaitUntil and wakes others only through NotifyAll (a plain
// cv.notify does not wake a WaitUntil here). A thread that is not a participant may wait too; it
// is woken by time or NotifyAll, but time does not wait for it. A participant that starts
// another must see it registered before it waits itself (else time may run past the newcomer's
// first deadline): StartClockThread does that. `duetd --replay` runs the studio on it.
// Thread-safe.
class VirtualClock final : public Clock {
 public:
  // `utc_minus_mono_ns`: wall time minus Now(), the offset of the run being replayed.
  explicit VirtualClock(MonoNs start = 0, int64_t utc_minus_mono_ns = 0)
      : now_(start), utc_minus_mono_ns_(utc_minus_mono_ns) {}
  MonoNs Now() const override { return now_.load(std::memory_order_acquire); }
  void WaitUntil(std::unique_lock<std::mutex>& lock, std::condition_variable& cv,
                 MonoNs deadline) const override;
  void NotifyAll(std::condition_variable& cv) const override;
  int64_t UtcNs() const override { return Now() + utc_minus_mono_ns_; }
  void ThreadStarting() const override;
  void ThreadBegins() const override;
  void ThreadEnds() const override;

  // Registers the calling thread for its lifetime: time does not move while it runs.
  class Participant {
   public:
    explicit Participant(const VirtualClock* clock);
    ~Participant();
    Participant(const Participant&) = delete;
    Participant& operator=(const Participant&) = delete;

   private:
    const VirtualClock* clock_;
  };

  // Participants, and those of them waiting now (for tests and diagnostics).
  int participants() const;
  int waiting() const;

 private:
  struct Waiter {
    MonoNs deadline;
    const std::condition_variable* cv;
    bool participant;
    bool woken = false;
  };
  // Moves time to the earliest deadline once every participant waits, and wakes what is due.
  void MaybeAdvanceLocked() const;

  mutable std::atomic<MonoNs> now_;
  const int64_t utc_minus_mono_ns_;
  mutable std::mutex mu_;
  mutable std::condition_variable wake_;
  mutable std::vector<Waiter*> waiters_;
  mutable int participants_ = 0;
  mutable int participants_waiting_ = 0;  // in WaitUntil and not yet woken
};

}  // namespace duet
