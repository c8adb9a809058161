#pragma once
// A take's preview/ folder from a generation result:
//   A.bvh, B.bvh        both actors at `rate` (a take's house rate; `duet generate` 30 fps), each
//                       on their own skeleton (GenerateResult::source)
//   A_face.csv, ...     face weights in the Live Link Face CSV layout, one row per frame at
//                       `rate`, timecodes from the take's start; head yaw/pitch/roll from the
//                       generated head joint
//   preview.png         both skeletons from above and from the front at six instants, the two
//                       audio envelopes under them
//   generation.json     model, seed, steps, timings (the caller's JSON, plus the file list)

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"
#include "generator/generator.h"
#include "generator/render/png.h"
#include "nlohmann/json.hpp"

namespace duet::gen {

// Both actors from above and from the front at `instants` evenly spaced instants (A blue, B
// orange, as the legend says), the speech envelopes under them, each instant's house timecode on
// the axis (`start_frame` is the take's first house frame at `rate`; the motion is at 30 fps).
Raster RenderPreview(const GenerateResult& result, const Example& input, int instants = 6, int64_t start_frame = 0,
                     FrameRate rate = FrameRate());

// The generated 30 fps motion is resampled to `rate` (faces by the nearest frame); `frames`
// (> 0) is the take's length at that rate, the last generated frame held to reach it.
absl::StatusOr<std::vector<std::string>> WritePreview(const std::string& dir, const GenerateResult& result,
                                                      const Example& input, int64_t start_frame, FrameRate rate,
                                                      nlohmann::json generation, int64_t frames = 0);

}  // namespace duet::gen
