#pragma once
// Ctrl-C (SIGINT) and SIGTERM for duetctl's streaming commands: a stream the user ends is a
// success (exit 0), a stream that ends by itself means duetd went away (exit 3). The signals are
// blocked in every thread and taken by one watcher thread, which cancels what the command
// registered; with nothing registered the process exits at once (130, as the shell expects).

#include <functional>

namespace duet::ctl {

// Call first in main(), before any thread (gRPC's included) starts.
void InstallInterruptWatcher();
// Runs `cancel` (from the watcher thread) on the next SIGINT or SIGTERM; empty: exit at once.
void OnInterrupt(std::function<void()> cancel);
// Whether the user interrupted.
bool Interrupted();

}  // namespace duet::ctl
