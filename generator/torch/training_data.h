#pragma once
// Examples turned into tensors once, and random training crops from them. Crops pick an
// example in proportion to its length and a start frame uniformly; body crops swap which
// actor comes first half of the time (placement follows), so the joint model does not learn
// that A stands on the left.

#include <torch/torch.h>

#include <random>
#include <vector>

#include "generator/data/dataset.h"
#include "generator/data/pose_vector.h"
#include "generator/torch/common.h"

namespace duet::gen {

struct TrainingBatch {
  torch::Tensor x0;      // [B, W, D] standardised targets
  torch::Tensor cond;    // [B, W, C]
  torch::Tensor style;   // [B] (face)
  torch::Tensor facing;  // [B] (face)
};

class TrainingData {
 public:
  TrainingData(std::vector<Example> examples, int text_dims, uint64_t seed);
  // Other examples (a validation split) on `fitted`'s scalers and style names, so that its losses
  // compare with the training data's. INVALID_ARGUMENT for another skeleton.
  static absl::StatusOr<TrainingData> OnScalersOf(std::vector<Example> examples, const TrainingData& fitted);
  const std::vector<Example>& examples() const { return examples_; }
  const PoseVectorCodec& pose_codec() const { return codec_; }
  const std::vector<std::string>& styles() const { return styles_; }
  int64_t pose_model_dims() const { return pose_.active_dims(); }  // per actor, what the body model sees
  // Scalers, skeleton, style names and text dims: what a checkpoint needs to generate.
  nlohmann::json Meta() const;

  TrainingBatch BodyBatch(int64_t batch, int64_t window, bool partner, std::mt19937_64& rng) const;
  TrainingBatch FaceBatch(int64_t batch, int64_t window, std::mt19937_64& rng) const;

 private:
  struct Prepared {
    std::array<torch::Tensor, 2> pose;   // [T, P] raw, heading relative to frame 0
    std::array<RootTrack, 2> track;
    std::array<torch::Tensor, 2> cond;   // [T, C] actor conditioning
    std::array<torch::Tensor, 2> mel;    // [T, 27] standardised
    std::array<torch::Tensor, 2> face;   // [T, 52] standardised (undefined without faces)
    std::array<int64_t, 2> style{};
    std::array<torch::Tensor, 2> facing; // [T] float
  };
  TrainingData(std::vector<Example> examples, const TrainingData& fitted);
  void Prepare();  // prepared_ from examples_ on the scalers and styles set
  std::pair<size_t, int64_t> Pick(int64_t window, std::mt19937_64& rng) const;
  torch::Tensor Crop(const Prepared& p, int actor, int64_t start, int64_t window) const;  // standardised pose

  std::vector<Example> examples_;
  PoseVectorCodec codec_;
  int text_dims_;
  std::vector<std::string> styles_;
  Scaler mel_, pose_, face_;
  std::vector<Prepared> prepared_;
};

}  // namespace duet::gen
