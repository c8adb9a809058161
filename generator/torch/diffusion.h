#pragma once
// Diffusion schedules and the DDPM / DDIM samplers shared by the body (epsilon-predicting) and
// face (x0-predicting) models. Every random draw comes from the caller's explicit generator, so
// a seed reproduces a result bit for bit.

#include <torch/torch.h>

#include <functional>

namespace duet::gen {

enum class Prediction { kEpsilon = 1, kSample = 2 };  // what the denoiser returns

struct NoiseSchedule {
  // LDA: Linear(150, 0.01, 0.7).
  static NoiseSchedule Linear(int64_t steps, double beta_start, double beta_end);
  int64_t steps() const { return betas.size(0); }
  torch::Tensor betas;           // [N], double
  torch::Tensor alphas_cumprod;  // [N], double
};

// denoise(x_t, t) -> epsilon or x0 (per `prediction`), t the original step index.
using Denoiser = std::function<torch::Tensor(const torch::Tensor& x_t, int64_t t)>;

// Ancestral DDPM over all steps, fixed-small variance, no noise at the last step.
torch::Tensor SampleDdpm(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, at::Generator& gen);
// DDIM over `steps` evenly spaced original steps (N-1 ... 0), eta = 0 deterministic.
torch::Tensor SampleDdim(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, int64_t steps, double eta, at::Generator& gen);
// Options of the windowed / in-painting DDIM used by long previews.
struct DdimOptions {
  int64_t steps = 20;
  double eta = 0;
  // Where `known_mask` is true the sample is pinned to `known` (noised to each step's level
  // before the denoiser sees it, exact at the end): the overlap with the previous window.
  torch::Tensor known, known_mask;
  double clip_x0 = 0;  // > 0: clamp the x0 estimate to [-clip_x0, clip_x0] (standardised data)
  std::function<void(int64_t done, int64_t total)> on_step;
  std::function<bool()> cancelled;  // polled between steps; true stops with an undefined tensor
};
torch::Tensor SampleDdim(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, const DdimOptions& options, at::Generator& gen);

// The DDIM steps it visits, largest first.
std::vector<int64_t> DdimSteps(int64_t train_steps, int64_t steps);

// The training target and noised input for a step: x_t = sqrt(a) x0 + sqrt(1 - a) eps.
torch::Tensor AddNoise(const NoiseSchedule& s, const torch::Tensor& x0, const torch::Tensor& eps, int64_t t);

}  // namespace duet::gen
