#pragma once
// Training and generation examples: both actors of one take at 30 fps, read from Duet take
// bundles (their export/ folder) or from folders in the InterAct dataset layout
// (docs/generator.md, "Data"). Plain C++; the LibTorch side turns examples into tensors.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"
#include "generator/motion/actions.h"
#include "generator/motion/bvh.h"

namespace duet::gen {

inline constexpr int kMelBands = 27;
inline constexpr int kFaceDims = 52;          // ARKit blendshapes, Live Link Face order
inline constexpr double kFacingHalfArcDeg = 30;  // the paper's 60-degree arc of central vision

struct ActorTrack {
  std::string name;                           // "A"
  std::vector<std::vector<float>> mel;        // [T][27]
  std::vector<std::vector<float>> text;       // [T][text_dims], zeros without a sidecar
  std::vector<motion::Action> action;         // [T]
  std::vector<std::vector<double>> bvh;       // [T][channels]; empty when generating from audio
  std::vector<std::vector<float>> face;       // [T][52]; empty when the source has none
  std::vector<uint8_t> facing;                // [T] the partner's head inside the arc
};

struct Example {
  std::string name;                           // source folder (and stem)
  int frames = 0;
  motion::Skeleton skeleton;
  std::array<ActorTrack, 2> actors;
};

struct LoadOptions {
  int text_dims = 8;
  bool require_face = false;
};

// One folder: a take bundle (take.json + export/), an InterAct-layout folder (bvhs/, wav/, ...),
// or any folder above those (searched recursively). Examples shorter than a second are
// skipped; a folder with none is NOT_FOUND.
absl::StatusOr<std::vector<Example>> LoadExamples(const std::vector<std::string>& folders,
                                                  const LoadOptions& options);
absl::StatusOr<Example> LoadBundle(const std::string& bundle_dir, const LoadOptions& options);

// Per frame: is the other actor's head within kFacingHalfArcDeg of this actor's head forward
// (+Z of the head joint, the BVH convention)? Uses the joint named like "head" or the root.
std::vector<uint8_t> FacingFlags(const motion::Skeleton& s, const std::vector<std::vector<double>>& self,
                                 const std::vector<std::vector<double>>& other);

// Text sidecar: CSV "frame,t0,...,t{n-1}" (header first), one row per 30 fps frame; missing
// frames are zeros, extra columns are an error.
// The take bundles (a folder with take.json and export/scenario.json) and InterAct-layout folders
// (with bvhs/) under `folder`, recursively, each sorted.
void FindDataFolders(const std::string& folder, std::vector<std::filesystem::path>* bundles,
                     std::vector<std::filesystem::path>* interact);

absl::StatusOr<std::vector<std::vector<float>>> ReadTextSidecar(const std::string& path, int frames, int dims);
// Per-frame action labels from a CSV: the column named `column` (or "action"), else a file of
// one label per line.
absl::StatusOr<std::vector<motion::Action>> ReadActionsCsv(const std::string& path, const std::string& column);
// Live Link Face CSV (Timecode, BlendShapeCount, 52 ARKit names, head/eye columns): [T][52].
absl::StatusOr<std::vector<std::vector<float>>> ReadLiveLinkCsv(const std::string& path);
absl::Status WriteLiveLinkCsv(const std::string& path, const std::vector<std::vector<float>>& weights,
                              const std::vector<std::array<float, 3>>& head_yaw_pitch_roll,
                              int64_t start_frame, FrameRate rate);
// A .npy array of float32 or float64, C order, 2-D.
absl::StatusOr<std::vector<std::vector<float>>> ReadNpy(const std::string& path);

}  // namespace duet::gen
