#include "generator/torch/diffusion.h"

#include <cmath>

namespace duet::gen {
namespace {

double At(const torch::Tensor& t, int64_t i) { return t[i].item<double>(); }

// Both predictions from either.
void Split(Prediction p, const torch::Tensor& out, const torch::Tensor& x_t, double abar, torch::Tensor* eps,
           torch::Tensor* x0) {
  if (p == Prediction::kEpsilon) {
    *eps = out;
    *x0 = (x_t - std::sqrt(1 - abar) * out) / std::sqrt(abar);
  } else {
    *x0 = out;
    *eps = (x_t - std::sqrt(abar) * out) / std::sqrt(1 - abar);
  }
}

}  // namespace

NoiseSchedule NoiseSchedule::Linear(int64_t steps, double beta_start, double beta_end) {
  NoiseSchedule s;
  s.betas = torch::linspace(beta_start, beta_end, steps, torch::kDouble);
  s.alphas_cumprod = torch::cumprod(1 - s.betas, 0);
  return s;
}

torch::Tensor AddNoise(const NoiseSchedule& s, const torch::Tensor& x0, const torch::Tensor& eps, int64_t t) {
  const double a = At(s.alphas_cumprod, t);
  return std::sqrt(a) * x0 + std::sqrt(1 - a) * eps;
}

torch::Tensor SampleDdpm(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, at::Generator& gen) {
  torch::Tensor x = torch::randn(shape, gen, torch::kFloat);
  for (int64_t t = s.steps() - 1; t >= 0; --t) {
    const double beta = At(s.betas, t), abar = At(s.alphas_cumprod, t);
    const double abar_prev = t > 0 ? At(s.alphas_cumprod, t - 1) : 1.0;
    torch::Tensor eps, x0;
    Split(prediction, denoise(x, t), x, abar, &eps, &x0);
    x = (x - beta / std::sqrt(1 - abar) * eps) / std::sqrt(1 - beta);
    if (t > 0) {
      const double var = beta * (1 - abar_prev) / (1 - abar);
      x = x + std::sqrt(var) * torch::randn(shape, gen, torch::kFloat);
    }
  }
  return x;
}

std::vector<int64_t> DdimSteps(int64_t train_steps, int64_t steps) {
  steps = std::clamp<int64_t>(steps, 1, train_steps);
  std::vector<int64_t> out;
  for (int64_t k = steps - 1; k >= 0; --k) {
    out.push_back(steps == 1 ? train_steps - 1 : std::llround(static_cast<double>(k) * (train_steps - 1) / (steps - 1)));
  }
  return out;
}

torch::Tensor SampleDdim(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, int64_t steps, double eta, at::Generator& gen) {
  DdimOptions o;
  o.steps = steps;
  o.eta = eta;
  return SampleDdim(s, denoise, prediction, shape, o, gen);
}

torch::Tensor SampleDdim(const NoiseSchedule& s, const Denoiser& denoise, Prediction prediction,
                         at::IntArrayRef shape, const DdimOptions& o, at::Generator& gen) {
  torch::Tensor x = torch::randn(shape, gen, torch::kFloat);
  const bool inpaint = o.known.defined() && o.known_mask.defined();
  const std::vector<int64_t> ts = DdimSteps(s.steps(), o.steps);
  for (size_t i = 0; i < ts.size(); ++i) {
    if (o.cancelled && o.cancelled()) return {};
    const int64_t t = ts[i];
    const double abar = At(s.alphas_cumprod, t);
    const double abar_prev = i + 1 < ts.size() ? At(s.alphas_cumprod, ts[i + 1]) : 1.0;
    if (inpaint) x = torch::where(o.known_mask, AddNoise(s, o.known, torch::randn(shape, gen, torch::kFloat), t), x);
    torch::Tensor eps, x0;
    Split(prediction, denoise(x, t), x, abar, &eps, &x0);
    if (o.clip_x0 > 0) {
      x0 = x0.clamp(-o.clip_x0, o.clip_x0);
      eps = (x - std::sqrt(abar) * x0) / std::sqrt(1 - abar);
    }
    const double sigma = o.eta * std::sqrt((1 - abar_prev) / (1 - abar)) * std::sqrt(1 - abar / abar_prev);
    x = std::sqrt(abar_prev) * x0 + std::sqrt(std::max(0.0, 1 - abar_prev - sigma * sigma)) * eps;
    if (sigma > 0) x = x + sigma * torch::randn(shape, gen, torch::kFloat);
    if (o.on_step) o.on_step(static_cast<int64_t>(i + 1), static_cast<int64_t>(ts.size()));
  }
  if (inpaint) x = torch::where(o.known_mask, o.known, x);
  return x;
}

}  // namespace duet::gen
