#pragma once
// `duet inspect DATA...`: what the generator's loader would make of a researcher's data, per take
// and actor, before any training: the skeleton's joints (motion::ReadSkeleton), units and up axis,
// the motion's rate and length, the audio's rate, channels and length, the SIT / WALK / STAND
// frame counts (from the labels when there are some, else from the hips), and warnings. A file
// that does not fit the layout is a warning, not an error.

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "generator/data/dataset.h"
#include "nlohmann/json.hpp"

namespace duet::gen {

struct InspectedActor {
  std::string name;
  std::string bvh, audio;
  std::map<std::string, std::string> joints;  // role -> joint name ("hips", "head", ...)
  std::string units, up;
  double source_fps = 0;
  int64_t source_frames = 0;
  int64_t model_frames = 0;                   // at the model's 30 fps
  int audio_rate = 0, audio_channels = 0;
  double audio_seconds = 0;
  std::map<std::string, int64_t> actions;     // "SIT", "WALK", "STAND" -> frames at 30 fps
  std::string actions_from;                   // "labels" or "hips"
  std::vector<std::string> warnings;
};

struct InspectedTake {
  std::string path;
  std::string layout;  // "bundle" or "interact"
  std::vector<InspectedActor> actors;
  std::vector<std::string> warnings;
};

struct Inspection {
  std::vector<InspectedTake> takes;
  std::vector<std::string> skipped;  // files that do not fit a layout, each with why
};

// NOT_FOUND for a folder that is not there.
absl::StatusOr<Inspection> InspectData(const std::vector<std::string>& folders, const LoadOptions& options = {});
nlohmann::json InspectionJson(const Inspection& in);
std::string InspectionText(const Inspection& in);

}  // namespace duet::gen
