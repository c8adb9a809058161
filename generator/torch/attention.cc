#include "generator/torch/attention.h"

#include <cmath>

namespace duet::gen {

MultiHeadAttentionImpl::MultiHeadAttentionImpl(int64_t embed_dim_in, int64_t heads_in)
    : embed_dim(embed_dim_in), heads(heads_in), head_dim(embed_dim_in / heads_in) {
  TORCH_CHECK(embed_dim % heads == 0, "embed_dim must divide into heads");
  q = register_module("q", torch::nn::Linear(embed_dim, embed_dim));
  k = register_module("k", torch::nn::Linear(embed_dim, embed_dim));
  v = register_module("v", torch::nn::Linear(embed_dim, embed_dim));
  out = register_module("out", torch::nn::Linear(embed_dim, embed_dim));
}

torch::Tensor MultiHeadAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& key_value,
                                              const torch::Tensor& bias, const torch::Tensor& key_padding_mask,
                                              torch::Tensor* weights) {
  const int64_t n = query.size(0), l = query.size(1), s = key_value.size(1);
  auto split = [&](const torch::Tensor& x, int64_t len) {
    return x.view({n, len, heads, head_dim}).transpose(1, 2);  // [N, H, len, D]
  };
  const torch::Tensor qh = split(q(query), l), kh = split(k(key_value), s), vh = split(v(key_value), s);
  torch::Tensor logits = torch::matmul(qh, kh.transpose(-2, -1)) / std::sqrt(static_cast<double>(head_dim));
  if (bias.defined()) logits = logits + bias.unsqueeze(0);
  if (key_padding_mask.defined()) {
    logits = logits.masked_fill(key_padding_mask.view({n, 1, 1, s}), -std::numeric_limits<float>::infinity());
  }
  const torch::Tensor p = torch::softmax(logits, -1);
  if (weights != nullptr) *weights = p;
  const torch::Tensor y = torch::matmul(p, vh).transpose(1, 2).reshape({n, l, embed_dim});
  return out(y);
}

RelativePositionBiasImpl::RelativePositionBiasImpl(int64_t heads_in, int64_t max_distance_in)
    : heads(heads_in), max_distance(max_distance_in) {
  table = register_parameter("table", torch::zeros({heads, 2 * max_distance + 1}));
}

torch::Tensor RelativePositionBiasImpl::forward(int64_t length_q, int64_t length_k) {
  const torch::Tensor i = torch::arange(length_q, torch::kLong).unsqueeze(1);
  const torch::Tensor j = torch::arange(length_k, torch::kLong).unsqueeze(0);
  const torch::Tensor rel = (j - i).clamp(-max_distance, max_distance) + max_distance;  // [L, S]
  return table.index_select(1, rel.flatten()).view({heads, length_q, length_k});
}

torch::Tensor PeriodicBias(int64_t heads, int64_t length_q, int64_t length_k, int64_t period) {
  // ALiBi slopes: 2^(-8 h / H) for h = 1..H.
  std::vector<float> slopes;
  for (int64_t h = 1; h <= heads; ++h) slopes.push_back(static_cast<float>(std::pow(2.0, -8.0 * static_cast<double>(h) / static_cast<double>(heads))));
  const torch::Tensor slope = torch::tensor(slopes).view({heads, 1, 1});
  const torch::Tensor i = torch::arange(length_q, torch::kFloat).unsqueeze(1);
  const torch::Tensor j = torch::arange(length_k, torch::kFloat).unsqueeze(0);
  const torch::Tensor dist = torch::floor(torch::abs(i - j) / static_cast<double>(period));
  return -slope * dist.unsqueeze(0);
}

}  // namespace duet::gen
