#pragma once
// The writer of a frame stream (color, depth, face, mocap): one MCAP file. It places each frame
// on the take's slot grid (PlaceFrame, cut.h), decides writes, duplicates and gaps (DecideSlot)
// and chunks the file by half seconds of the take.

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/stream_writer.h"
#include "duet/base/file.h"

namespace duet {

// Opens `dir`/`rel_file` for `stream` and writes its MCAP header, schema and channel.
absl::StatusOr<std::unique_ptr<StreamWriter>> OpenFrameWriter(CaptureStream* stream, const std::string& dir,
                                                              std::string rel_file, mcap::Compression compression,
                                                              int zstd_level, const TakeTiming& t,
                                                              std::shared_ptr<WriteBudget> budget);

}  // namespace duet
