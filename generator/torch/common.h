#pragma once
// Pieces shared by training, generation and evaluation (LibTorch side): standardisation
// scalers, per-frame conditioning, model configs as JSON and the checkpoint file.
//
// A checkpoint is one LibTorch archive: "model" (the module's parameters) and "meta" (UTF-8
// JSON as a uint8 tensor: kind, config, scalers, skeleton as BVH text, style names, training
// step, data). The optimizer state lives in "<model>.state" beside it, only for resuming.

#include <torch/torch.h>

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "generator/data/dataset.h"
#include "generator/data/pose_vector.h"
#include "generator/torch/models.h"
#include "nlohmann/json.hpp"

namespace duet::gen {

struct Scaler {
  std::vector<float> mean, std;
  // Dimensions that vary in the data (the rest are constant: a model would only spend capacity
  // on their noise). Empty: all. Reduce/Expand go between all dimensions and these.
  std::vector<int64_t> active;
  static Scaler Fit(const std::vector<const std::vector<float>*>& rows, float min_std);
  torch::Tensor Apply(const torch::Tensor& x) const;    // [..., D]
  torch::Tensor Invert(const torch::Tensor& x) const;
  torch::Tensor Reduce(const torch::Tensor& x) const;   // standardise, keep the active dims
  torch::Tensor Expand(const torch::Tensor& x) const;   // the inverse; constant dims at their mean
  int64_t active_dims() const { return active.empty() ? static_cast<int64_t>(mean.size()) : static_cast<int64_t>(active.size()); }
  nlohmann::json ToJson() const;
  static Scaler FromJson(const nlohmann::json& j);
};

nlohmann::json BodyConfigToJson(const BodyConfig& c);
BodyConfig BodyConfigFromJson(const nlohmann::json& j, BodyConfig base = {});
nlohmann::json FaceConfigToJson(const FaceConfig& c);
FaceConfig FaceConfigFromJson(const nlohmann::json& j, FaceConfig base = {});

// [T][rows] -> [T, D] float tensor.
torch::Tensor ToTensor(const std::vector<std::vector<float>>& rows);
std::vector<std::vector<float>> FromTensor(const torch::Tensor& t);  // [T, D]

// Per actor per frame: standardised mel, text, one-hot action. [T, 27 + text + 3].
torch::Tensor ActorConditioning(const ActorTrack& a, const Scaler& mel, int64_t frames);
int64_t ActorConditioningDims(int text_dims);
// The partner's placement in my frame: dx, dz (metres, my heading frame), sin and cos of
// their heading minus mine. [4].
torch::Tensor PlacementFeatures(double my_x, double my_z, double my_yaw, double their_x, double their_z,
                                double their_yaw);

absl::Status SaveCheckpoint(const std::string& path, const nlohmann::json& meta, torch::nn::Module& model);
// Reads the meta and, when `model` is given (built from that meta's config), its weights.
absl::StatusOr<nlohmann::json> LoadCheckpoint(const std::string& path, torch::nn::Module* model);
// Meta alone (cheap: the archive is read, the weights not applied).
absl::StatusOr<nlohmann::json> ReadCheckpointMeta(const std::string& path);

}  // namespace duet::gen
