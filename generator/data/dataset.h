#pragma once
// Training and generation examples: both actors of one take at 30 fps, read from Duet take
// bundles (their export/ folder) or from folders in the InterAct dataset layout
// (docs/generator.md, "Data"). Plain C++; the LibTorch side turns examples into tensors.

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"
#include "duet/motion/actions.h"
#include "duet/motion/bvh.h"
#include "generator/motion/conform.h"
#include "nlohmann/json_fwd.hpp"

namespace duet::gen {

inline constexpr int kMelBands = 27;
inline constexpr int kFaceDims = 52;          // ARKit blendshapes, Live Link Face order
inline constexpr double kFacingHalfArcDeg = 30;  // the paper's 60-degree arc of central vision

struct ActorTrack {
  std::string name;                           // "A"
  std::vector<std::vector<float>> mel;        // [T][27]
  std::vector<std::vector<float>> text;       // [T][text_dims], zeros without a sidecar
  std::vector<motion::Action> action;         // [T]
  std::vector<std::vector<double>> bvh;       // [T][channels] on Example::skeleton (the model frame); empty when generating from audio
  // The actor's own skeleton as the source file had it, and the way there from the model frame
  // (null when generating from audio: the model's own skeletons apply).
  std::shared_ptr<const motion::SkeletonConformer> source;
  std::vector<std::vector<float>> face;       // [T][52]; empty when the source has none
  std::vector<uint8_t> facing;                // [T] the partner's head inside the arc
};

struct Example {
  std::string name;                           // source folder (and stem)
  int frames = 0;
  motion::Skeleton skeleton;                  // the model frame (motion/conform.h): cm, +Y up, hips first
  std::array<ActorTrack, 2> actors;
};

struct LoadOptions {
  int text_dims = 8;
  bool require_face = false;
  // Role ("hips", "head", "left_hand", ...) -> joint name, over the mapping table
  // (motion/skeleton_map.h); the config's `skeleton_map`.
  std::map<std::string, std::string> skeleton_map;
};

// What the loader passed over, each with why: files that do not fit a layout, takes missing a
// partner, examples shorter than a second.
struct LoadReport {
  std::vector<std::string> skipped;
};

// One folder: a take bundle (take.json + export/), an InterAct-layout folder (bvhs/, wav/, ...),
// or any folder above those (searched recursively). Files that do not fit the layout, takes
// missing their partner and examples shorter than a second are skipped and listed in `report`;
// a file that fits and cannot be read is an error naming it; a folder with no example is
// NOT_FOUND (saying so when it holds loose .bvh files, which are not a layout).
absl::StatusOr<std::vector<Example>> LoadExamples(const std::vector<std::string>& folders,
                                                  const LoadOptions& options, LoadReport* report = nullptr);
absl::StatusOr<Example> LoadBundle(const std::string& bundle_dir, const LoadOptions& options);

// One BVH file as the model sees it: resampled to 30 fps, its skeleton read (with `options`'s
// map) and brought to the model frame. `source` gets the actor's own skeleton.
absl::StatusOr<motion::Bvh> LoadModelMotion(const std::string& path, const LoadOptions& options,
                                            std::shared_ptr<const motion::SkeletonConformer>* source);
// The same for a BVH already read (`path` names it in errors).
absl::StatusOr<motion::Bvh> ModelMotionOf(const motion::Bvh& read, const std::string& path, const LoadOptions& options,
                                          std::shared_ptr<const motion::SkeletonConformer>* source);

// Per frame: is the other actor's head within kFacingHalfArcDeg of this actor's head forward?
// `head` is the head joint (-1: the joint named like "head", else the root) and `head_forward`
// its forward axis in its own frame (+Z, the BVH convention, unless the skeleton reading says
// otherwise: SkeletonConformer::head_forward).
std::vector<uint8_t> FacingFlags(const motion::Skeleton& s, const std::vector<std::vector<double>>& self,
                                 const std::vector<std::vector<double>>& other, int head = -1,
                                 motion::Vec3 head_forward = {0, 0, 1});

// The take bundles (a folder with take.json and export/scenario.json) and InterAct-layout folders
// (with bvhs/) under `folder`, recursively, each sorted.
void FindDataFolders(const std::string& folder, std::vector<std::filesystem::path>* bundles,
                     std::vector<std::filesystem::path>* interact);

// Text sidecar: CSV "frame,t0,...,t{n-1}" (header first), one row per 30 fps frame; missing
// frames are zeros, extra columns are an error.

absl::StatusOr<std::vector<std::vector<float>>> ReadTextSidecar(const std::string& path, int frames, int dims);
// Per-frame action labels from a CSV: the column named `column` (or "action"), else a file of
// one label per line.
absl::StatusOr<std::vector<motion::Action>> ReadActionsCsv(const std::string& path, const std::string& column);
// Live Link Face CSV (Timecode, BlendShapeCount, 52 ARKit names, head/eye columns): [T][52].
absl::StatusOr<std::vector<std::vector<float>>> ReadLiveLinkCsv(const std::string& path);
absl::Status WriteLiveLinkCsv(const std::string& path, const std::vector<std::vector<float>>& weights,
                              const std::vector<std::array<float, 3>>& head_yaw_pitch_roll,
                              int64_t start_frame, FrameRate rate);
// A skeleton as a model file keeps it (SkeletonConformer::Saved as JSON), and back.
nlohmann::json SkeletonToJson(const motion::SkeletonConformer& c);
absl::StatusOr<motion::SkeletonConformer> SkeletonFromJson(const nlohmann::json& j);

// A .npy array of float32 or float64, C order, 2-D.
absl::StatusOr<std::vector<std::vector<float>>> ReadNpy(const std::string& path);

}  // namespace duet::gen
