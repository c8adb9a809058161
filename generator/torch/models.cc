#include "generator/torch/models.h"

#include <cmath>
#include <limits>

namespace duet::gen {

torch::Tensor StepEmbedding(const torch::Tensor& steps, int64_t dims) {
  const int64_t half = dims / 2;
  const torch::Tensor freq = torch::exp(-std::log(10000.0) * torch::arange(half, torch::kFloat) / static_cast<double>(half));
  const torch::Tensor arg = steps.to(torch::kFloat).unsqueeze(1) * freq.unsqueeze(0);
  return torch::cat({torch::sin(arg), torch::cos(arg)}, 1);
}

BodyLayerImpl::BodyLayerImpl(int64_t c, int64_t heads, int64_t dilation, int64_t max_distance) : channels(c) {
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
  attention = register_module("attention", MultiHeadAttention(c, heads));
  position = register_module("position", RelativePositionBias(heads, max_distance));
  step_proj = register_module("step_proj", torch::nn::Linear(c, c));
  dilated = register_module("dilated", torch::nn::Conv1d(torch::nn::Conv1dOptions(c, 2 * c, 3).dilation(dilation).padding(dilation)));
  cond_proj = register_module("cond_proj", torch::nn::Conv1d(torch::nn::Conv1dOptions(c, 2 * c, 1)));
  out_proj = register_module("out_proj", torch::nn::Conv1d(torch::nn::Conv1dOptions(c, 2 * c, 1)));
}

std::pair<torch::Tensor, torch::Tensor> BodyLayerImpl::forward(const torch::Tensor& x, const torch::Tensor& step,
                                                               const torch::Tensor& cond) {
  const int64_t frames = x.size(1);
  torch::Tensor y = x + step_proj(step).unsqueeze(1);
  const torch::Tensor n = norm(y);
  y = y + attention(n, n, position(frames, frames));
  const torch::Tensor z = dilated(y.transpose(1, 2)) + cond_proj(cond.transpose(1, 2));  // [N, 2C, T]
  const auto halves = z.chunk(2, 1);
  const torch::Tensor gated = torch::sigmoid(halves[0]) * torch::tanh(halves[1]);
  const auto out = out_proj(gated).chunk(2, 1);
  return {(x + out[0].transpose(1, 2)) / std::sqrt(2.0), out[1].transpose(1, 2)};
}

BodyDenoiserImpl::BodyDenoiserImpl(const BodyConfig& c) : config(c) {
  const int64_t ch = c.channels;
  input = register_module("input", torch::nn::Linear(c.input_dims(), ch));
  cond_in = register_module("cond_in", torch::nn::Linear(c.conditioning_dims(), ch));
  step1 = register_module("step1", torch::nn::Linear(ch, ch));
  step2 = register_module("step2", torch::nn::Linear(ch, ch));
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < c.layers; ++i) {
    layers->push_back(BodyLayer(ch, c.heads, int64_t{1} << (i % c.dilation_cycle), c.max_distance));
  }
  out1 = register_module("out1", torch::nn::Linear(ch, ch));
  out2 = register_module("out2", torch::nn::Linear(ch, c.input_dims()));
  const torch::Tensor betas = torch::linspace(c.beta_start, c.beta_end, c.diffusion_steps, torch::kDouble);
  noise_share = register_buffer("noise_share", (1 - torch::cumprod(1 - betas, 0)).sqrt().to(torch::kFloat));
  torch::NoGradGuard no_grad;
  out2->weight.zero_();
  out2->bias.zero_();
}

torch::Tensor BodyDenoiserImpl::forward(const torch::Tensor& x_t, const torch::Tensor& t, const torch::Tensor& cond) {
  torch::Tensor x = input(x_t);
  const torch::Tensor c = torch::silu(cond_in(cond));
  const torch::Tensor s = step2(torch::silu(step1(StepEmbedding(t, config.channels))));
  torch::Tensor skip = torch::zeros_like(x);
  for (const auto& m : *layers) {
    auto [next, sk] = m->as<BodyLayerImpl>()->forward(x, s, c);
    x = next;
    skip = skip + sk;
  }
  skip = skip / std::sqrt(static_cast<double>(config.layers));
  const torch::Tensor share = noise_share.index_select(0, t).view({-1, 1, 1});
  return share * x_t + out2(torch::silu(out1(skip)));
}

FaceLayerImpl::FaceLayerImpl(int64_t c, int64_t heads) {
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
  norm3 = register_module("norm3", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
  self_attention = register_module("self_attention", MultiHeadAttention(c, heads));
  cross_attention = register_module("cross_attention", MultiHeadAttention(c, heads));
  ff1 = register_module("ff1", torch::nn::Linear(c, 2 * c));
  ff2 = register_module("ff2", torch::nn::Linear(2 * c, c));
}

torch::Tensor FaceLayerImpl::forward(const torch::Tensor& x, const torch::Tensor& prefix, const torch::Tensor& audio,
                                     const torch::Tensor& self_bias, const torch::Tensor& cross_bias) {
  const torch::Tensor n = norm1(x);
  torch::Tensor y = x + self_attention(n, torch::cat({prefix, n}, 1), self_bias);
  y = y + cross_attention(norm2(y), audio, cross_bias);
  return y + ff2(torch::gelu(ff1(norm3(y))));
}

FaceDenoiserImpl::FaceDenoiserImpl(const FaceConfig& c) : config(c) {
  const int64_t ch = c.channels;
  input = register_module("input", torch::nn::Linear(c.face_dims, ch));
  audio_in = register_module("audio_in", torch::nn::Linear(c.audio_dims, ch));
  step1 = register_module("step1", torch::nn::Linear(ch, ch));
  step2 = register_module("step2", torch::nn::Linear(ch, ch));
  facing_in = register_module("facing_in", torch::nn::Linear(1, ch));
  style = register_module("style", torch::nn::Embedding(c.styles, ch));
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < c.layers; ++i) layers->push_back(FaceLayer(ch, c.heads));
  output = register_module("output", torch::nn::Linear(ch, c.face_dims));
}

torch::Tensor FaceDenoiserImpl::SelfBias(int64_t frames) const {
  const torch::Tensor periodic = PeriodicBias(config.heads, frames, frames, config.period);
  return torch::cat({torch::zeros({config.heads, frames, kPrefixTokens}), periodic}, 2);
}

torch::Tensor FaceDenoiserImpl::AlignmentBias(int64_t frames) const {
  const torch::Tensor i = torch::arange(frames, torch::kLong).unsqueeze(1);
  const torch::Tensor j = torch::arange(frames, torch::kLong).unsqueeze(0);
  const torch::Tensor outside = (i - j).abs() > config.align_band;
  const torch::Tensor bias = torch::zeros({frames, frames}).masked_fill(outside, -std::numeric_limits<float>::infinity());
  return bias.unsqueeze(0).expand({config.heads, frames, frames});
}

torch::Tensor FaceDenoiserImpl::forward(const torch::Tensor& x_t, const torch::Tensor& t, const torch::Tensor& audio,
                                        const torch::Tensor& style_id, const torch::Tensor& facing) {
  const int64_t frames = x_t.size(1);
  const torch::Tensor step = step2(torch::silu(step1(StepEmbedding(t, config.channels))));
  const torch::Tensor prefix = torch::stack({style(style_id), step, facing_in(facing.to(torch::kFloat).unsqueeze(1))}, 1);
  const torch::Tensor a = audio_in(audio);
  torch::Tensor x = input(x_t) + a;
  const torch::Tensor self_bias = SelfBias(frames), cross_bias = AlignmentBias(frames);
  for (const auto& m : *layers) x = m->as<FaceLayerImpl>()->forward(x, prefix, a, self_bias, cross_bias);
  return output(x);
}

double BodyMacs(const BodyConfig& c, int64_t frames) {
  const double t = static_cast<double>(frames), ch = static_cast<double>(c.channels);
  const double per_layer = t * (4 * ch * ch            // q, k, v, out
                                + 2 * t * ch           // logits and weighted sum
                                + 3 * ch * 2 * ch      // dilated conv
                                + 2 * ch * 2 * ch      // cond and out projections
                                + ch * ch);            // step projection (per frame upper bound)
  return static_cast<double>(c.layers) * per_layer +
         t * (static_cast<double>(c.input_dims()) * ch * 2 + static_cast<double>(c.conditioning_dims()) * ch + ch * ch);
}

double FaceMacs(const FaceConfig& c, int64_t frames) {
  const double t = static_cast<double>(frames), ch = static_cast<double>(c.channels);
  const double per_layer = t * (8 * ch * ch + 2 * (t + FaceDenoiserImpl::kPrefixTokens) * ch + 2 * t * ch + 4 * ch * ch);
  return static_cast<double>(c.layers) * per_layer +
         t * ch * static_cast<double>(2 * c.face_dims + c.audio_dims);
}

}  // namespace duet::gen
