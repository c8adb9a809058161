#pragma once
// The writer of a head rig's microphones: one BWF per channel. It cuts the capture at the
// device samples under the start and stop frames (by the stream's own LTC line when it agrees
// with the house clock, else its clock fit), fills gaps with silence, and feeds the live-mic
// selector, whose switches it records.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/stream_writer.h"
#include "daemon/core/take.h"
#include "duet/base/file.h"

namespace duet {

// Opens one BWF per channel of `stream` (`rel_files[c]` under `dir`, track `names[c]`); calls
// `on_live_mic` at each live-mic switch, from the writer's thread.
absl::StatusOr<std::unique_ptr<StreamWriter>> OpenAudioWriter(
    CaptureStream* stream, const std::string& dir, std::vector<std::string> rel_files, std::vector<std::string> names,
    const TakeInfo& info, const TakeTiming& t, std::shared_ptr<WriteBudget> budget,
    std::function<void(const LiveMicRecord&)> on_live_mic);

}  // namespace duet
