#pragma once
// Real two-person data from pieces a researcher has: a recorded conversation with its speaker
// diarization (RTTM) split into one voice per speaker, and loose mocap clips paired into an
// InterAct-layout folder with those voices, so that `duet train` can run on real skeletons and
// real speech (docs/generator.md, "A real-skeleton set").

#include <array>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet::gen {

struct SpeakerTurn {
  double start = 0, duration = 0;  // seconds
  std::string speaker;
};

// RTTM "SPEAKER file channel start duration <NA> <NA> who ..." lines; other lines (comments,
// other record types) are passed over. INVALID_ARGUMENT naming the line for a SPEAKER line that
// does not parse or has a negative time; NOT_FOUND without a SPEAKER line.
absl::StatusOr<std::vector<SpeakerTurn>> ReadRttm(const std::string& path);

// The speakers in order of first turn.
std::vector<std::string> Speakers(const std::vector<SpeakerTurn>& turns);

// `mono` at `rate` as one track per speaker in `speakers`: the recording where that speaker
// speaks (overlaps in both), silence elsewhere; `seconds` long, the recording tiled when it is
// shorter (0: its own length).
std::vector<std::vector<float>> SplitBySpeaker(const std::vector<float>& mono, int rate, const std::vector<SpeakerTurn>& turns,
                                               const std::vector<std::string>& speakers, double seconds = 0);

struct ClipPairOptions {
  std::string mocap;  // a folder of .bvh clips (any skeleton, any rate)
  std::string audio;  // the conversation
  std::string rttm;   // its diarization: the first two speakers are actors 1 and 2
  std::string out;    // the InterAct-layout folder to write (bvhs/, wav/)
};
struct ClipPairReport {
  std::vector<std::string> takes;  // "<stem A> + <stem B>: <clip A> with <clip B>, audio from <s> s"
};

// Take k pairs clip k (actor 1, the first speaker) with clip k+1 (actor 2, the second), clips in
// name order, as real_<speaker>_pairNN; each actor's WAV is their voice from the conversation,
// starting k * 7.5 s in (wrapping), as long as the shorter clip. INVALID_ARGUMENT for fewer than
// two clips or speakers.
absl::StatusOr<ClipPairReport> MakeClipPairs(const ClipPairOptions& options);

}  // namespace duet::gen
