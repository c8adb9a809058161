// VirtualClock: time moves only when every participant waits, straight to the earliest deadline;
// NotifyAll wakes a waiter at the same virtual time.

#include <gtest/gtest.h>

#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "duet/base/clock.h"

namespace duet {
namespace {

// Waits on `clock` until `t`, as the daemon's loops do (predicate re-checked around each wait).
void SleepUntil(const VirtualClock& clock, MonoNs t) {
  std::mutex mu;
  std::condition_variable cv;
  std::unique_lock<std::mutex> lock(mu);
  while (clock.Now() < t) clock.WaitUntil(lock, cv, t);
}

TEST(VirtualClockTest, ThreadsWakeInDeadlineOrderAtExactlyTheirDeadlines) {
  VirtualClock clock(1000);
  std::mutex log_mu;
  std::vector<std::string> log;
  auto note = [&](const std::string& who) {
    std::lock_guard<std::mutex> g(log_mu);
    log.push_back(who + "@" + std::to_string(clock.Now()));
  };
  std::thread a, b;
  {
    VirtualClock::Participant main(&clock);
    // Each thread is registered before main waits: it holds its Participant from its first line,
    // and main waits until both are in.
    a = std::thread([&] {
      VirtualClock::Participant p(&clock);
      for (MonoNs t : {1300, 1600, 1900}) {
        SleepUntil(clock, t);
        note("a");
      }
    });
    b = std::thread([&] {
      VirtualClock::Participant p(&clock);
      for (MonoNs t : {1500, 1600, 2500}) {
        SleepUntil(clock, t);
        note("b");
      }
    });
    while (clock.participants() < 3) std::this_thread::yield();
    // Real time passes; virtual time does not while main runs.
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    EXPECT_EQ(clock.Now(), 1000);
    SleepUntil(clock, 2000);
    note("main");
  }
  a.join();
  b.join();
  EXPECT_EQ(clock.Now(), 2500);
  // At 1600 both wake; their order there is the threads' own, so compare as sets per instant.
  std::vector<std::string> expected = {"a@1300", "b@1500", "a@1600", "b@1600", "a@1900", "main@2000", "b@2500"};
  ASSERT_EQ(log.size(), expected.size());
  std::vector<std::string> got = log;
  if (got[2] == "b@1600") std::swap(got[2], got[3]);
  EXPECT_EQ(got, expected);
}

TEST(VirtualClockTest, NotifyAllWakesAWaiterWithoutMovingTime) {
  VirtualClock clock(0);
  std::mutex mu;
  std::condition_variable cv;
  bool ready = false;
  MonoNs woke_at = -1;
  // Main takes part before the waiter starts: alone, the waiter would let time run to its deadline.
  auto main = std::make_unique<VirtualClock::Participant>(&clock);
  std::thread waiter([&] {
    VirtualClock::Participant p(&clock);
    std::unique_lock<std::mutex> lock(mu);
    while (!ready && clock.Now() < 1'000'000) clock.WaitUntil(lock, cv, 1'000'000);
    woke_at = clock.Now();
  });
  {
    while (clock.participants() < 2 || clock.waiting() < 1) std::this_thread::yield();
    SleepUntil(clock, 100);  // the waiter's deadline is later: time moves to 100 for main only
    EXPECT_EQ(clock.Now(), 100);
    {
      std::lock_guard<std::mutex> g(mu);
      ready = true;
    }
    clock.NotifyAll(cv);
    main.reset();
  }
  waiter.join();
  EXPECT_EQ(woke_at, 100);
  EXPECT_EQ(clock.Now(), 100);
}

TEST(VirtualClockTest, TimeWaitsForARunningParticipantAndRunsAheadOfRealTime) {
  VirtualClock clock(0);
  int ticks = 0;
  std::thread ticker([&] {
    VirtualClock::Participant p(&clock);
    // Ten virtual seconds in 10 ms steps.
    for (MonoNs t = 10 * kNsPerMs; t <= 10 * kNsPerSecond; t += 10 * kNsPerMs) {
      SleepUntil(clock, t);
      ++ticks;
    }
  });
  ticker.join();
  EXPECT_EQ(ticks, 1000);
  EXPECT_EQ(clock.Now(), 10 * kNsPerSecond);
  // With no participant, a waiter's deadline is still an event: time moves to it.
  std::thread lone([&] {
    VirtualClock::Participant p(&clock);
    SleepUntil(clock, 11 * kNsPerSecond);
  });
  lone.join();
  EXPECT_EQ(clock.Now(), 11 * kNsPerSecond);
}

}  // namespace
}  // namespace duet
