#pragma once
// `duetctl preview` and `duetctl snapshot`: a take's generated preview (queued or joined, its
// progress drawn, its files printed; or cancelled) and an actor's live face picture saved as a
// JPEG. Each returns the process exit code.

#include <cstdint>
#include <string>

#include "duetctl_context.h"

namespace duet::ctl {

// The files of the take's preview.
int PrintPreview(Context& c, const std::string& id);
// Queues (or joins) the take's preview job, draws its progress, then prints the files; with
// `cancel`, cancels the job instead and waits until it says so.
int Preview(Context& c, const std::string& id, bool regenerate, uint64_t seed, bool cancel);
// Saves an actor's next color (or depth) preview as a JPEG, written beside `out` and renamed into
// place so a reader never sees half a picture.
int Snapshot(Context& c, const std::string& actor, const std::string& out, bool depth, int timeout_s);

}  // namespace duet::ctl
