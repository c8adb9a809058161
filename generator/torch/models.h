#pragma once
// The two denoisers of the seed paper's preview generator, sized from a config:
//
// BodyDenoiser (LDA-style, epsilon prediction): DiffWave-like residual layers, each a pre-norm
// self-attention with a learned relative-position bias followed by a dilated convolution whose
// output, plus the projected conditioning, goes through a gated activation
// (sigmoid * tanh) into a residual and a skip path; the skips are summed. With `partner` the
// pose vector holds both actors side by side and the conditioning both actors' features and
// their relative placement; without it (the paper's single-person ablation) one actor and
// their own features. The output adds the Gaussian-optimal estimate to the network's:
// eps = sqrt(1 - abar_t) * x_t + F(x_t, t, c) (the denoiser that is exact for unit-variance
// Gaussian data, so F learns what the data adds to it). Without that skip a pose vector wider
// than the channel count cannot even pass pure noise through at the high-noise steps that
// dominate LDA's schedule.
//
// FaceDenoiser (DiffSpeaker-style, x0 prediction): pre-norm decoder layers whose
// self-attention sees three prefix key/value tokens (speaker style, diffusion step, facing
// flag) before the frames, with the periodic bidirectional bias between frames, then
// cross-attention to the audio features under a diagonal alignment band, then a feed-forward.

#include <torch/torch.h>

#include "generator/torch/attention.h"

namespace duet::gen {

struct BodyConfig {
  int64_t pose_dims = 0;        // per actor
  int64_t cond_dims = 0;        // per actor (mel + text + action + facing)
  bool partner = true;          // joint two-person model (false: the single-person ablation)
  int64_t layers = 6;
  int64_t channels = 96;
  int64_t heads = 4;
  int64_t dilation_cycle = 3;   // dilations 1, 2, 4, 1, 2, 4, ...
  int64_t max_distance = 48;    // relative-position bias range, frames
  int64_t diffusion_steps = 150;
  double beta_start = 0.01, beta_end = 0.7;
  // Derived sizes of the tensors the model takes.
  int64_t actors() const { return partner ? 2 : 1; }
  int64_t input_dims() const { return pose_dims * actors(); }
  int64_t conditioning_dims() const { return cond_dims * actors() + (partner ? kPlacementDims : 0); }
  static constexpr int64_t kPlacementDims = 4;  // partner dx, dz (m, in my heading frame), sin, cos of dyaw
};

struct FaceConfig {
  int64_t face_dims = 52;
  int64_t audio_dims = 54;      // own and partner mel
  int64_t styles = 8;           // speaker-style table
  int64_t layers = 2;
  int64_t channels = 128;
  int64_t heads = 4;
  int64_t period = 30;          // periodic bias period, frames (one second at 30 fps)
  int64_t align_band = 2;       // frames either side a frame's audio attention may reach
  int64_t diffusion_steps = 500;
  double beta_start = 1e-4, beta_end = 0.02;
};

// Sinusoidal embedding of integer steps [N] -> [N, dims].
torch::Tensor StepEmbedding(const torch::Tensor& steps, int64_t dims);

struct BodyLayerImpl : torch::nn::Module {
  BodyLayerImpl(int64_t channels, int64_t heads, int64_t dilation, int64_t max_distance);
  // x [N, T, C], step [N, C], cond [N, T, C] -> (next x, skip), both [N, T, C].
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& x, const torch::Tensor& step,
                                                  const torch::Tensor& cond);
  int64_t channels;
  torch::nn::LayerNorm norm{nullptr};
  MultiHeadAttention attention{nullptr};
  RelativePositionBias position{nullptr};
  torch::nn::Linear step_proj{nullptr};
  torch::nn::Conv1d dilated{nullptr}, cond_proj{nullptr}, out_proj{nullptr};
};
TORCH_MODULE(BodyLayer);

struct BodyDenoiserImpl : torch::nn::Module {
  explicit BodyDenoiserImpl(const BodyConfig& config);
  // x_t [N, T, input_dims], t [N] (int64), cond [N, T, conditioning_dims] -> epsilon.
  torch::Tensor forward(const torch::Tensor& x_t, const torch::Tensor& t, const torch::Tensor& cond);
  BodyConfig config;
  torch::Tensor noise_share;  // [steps] sqrt(1 - abar_t), a buffer
  torch::nn::Linear input{nullptr}, cond_in{nullptr}, step1{nullptr}, step2{nullptr}, out1{nullptr}, out2{nullptr};
  torch::nn::ModuleList layers{nullptr};
};
TORCH_MODULE(BodyDenoiser);

struct FaceLayerImpl : torch::nn::Module {
  FaceLayerImpl(int64_t channels, int64_t heads);
  // x [N, T, C], prefix [N, P, C], audio [N, T, C]; biases [H, T, P + T] and [H, T, T].
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& prefix, const torch::Tensor& audio,
                        const torch::Tensor& self_bias, const torch::Tensor& cross_bias);
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
  MultiHeadAttention self_attention{nullptr}, cross_attention{nullptr};
  torch::nn::Linear ff1{nullptr}, ff2{nullptr};
};
TORCH_MODULE(FaceLayer);

struct FaceDenoiserImpl : torch::nn::Module {
  explicit FaceDenoiserImpl(const FaceConfig& config);
  // x_t [N, T, face_dims], t [N], audio [N, T, audio_dims], style [N] (int64), facing [N]
  // (fraction of the window's frames in the paper's facing pose: each actor's head inside the
  // other's 60-degree arc) -> x0.
  torch::Tensor forward(const torch::Tensor& x_t, const torch::Tensor& t, const torch::Tensor& audio,
                        const torch::Tensor& style, const torch::Tensor& facing);
  // The self-attention bias: zeros over the prefix, periodic between frames. [H, T, P + T].
  torch::Tensor SelfBias(int64_t frames) const;
  torch::Tensor AlignmentBias(int64_t frames) const;  // [H, T, T], -inf outside the band
  FaceConfig config;
  static constexpr int64_t kPrefixTokens = 3;
  torch::nn::Linear input{nullptr}, audio_in{nullptr}, step1{nullptr}, step2{nullptr}, facing_in{nullptr}, output{nullptr};
  torch::nn::Embedding style{nullptr};
  torch::nn::ModuleList layers{nullptr};
};
TORCH_MODULE(FaceDenoiser);

// Multiply-accumulates of one denoiser call on T frames (batch 1), for GFLOP/s figures.
double BodyMacs(const BodyConfig& c, int64_t frames);
double FaceMacs(const FaceConfig& c, int64_t frames);

}  // namespace duet::gen
