#include "daemon/duetctl_interrupt.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <mutex>
#include <thread>

namespace duet::ctl {
namespace {

std::atomic<bool> interrupted{false};
std::mutex mu;
std::function<void()> handler;  // under mu

sigset_t Signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

}  // namespace

void InstallInterruptWatcher() {
  const sigset_t set = Signals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([set] {
    for (;;) {
      int sig = 0;
      if (sigwait(&set, &sig) != 0) continue;
      std::lock_guard<std::mutex> lock(mu);
      if (!handler) _exit(128 + sig);
      interrupted.store(true);
      handler();
    }
  }).detach();
}

void OnInterrupt(std::function<void()> cancel) {
  std::lock_guard<std::mutex> lock(mu);
  handler = std::move(cancel);
}

bool Interrupted() { return interrupted.load(); }

}  // namespace duet::ctl
