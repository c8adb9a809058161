#pragma once
// Attention written here rather than torch::nn::MultiheadAttention: Debian's LibTorch 1.13 C++
// module rejects 3-D float masks and adds bool masks to the logits as 0/1, so per-head biases
// (learned relative positions, periodic ALiBi) and masks are done by hand. Tensors are
// batch-first: [N, L, E].

#include <torch/torch.h>

namespace duet::gen {

struct MultiHeadAttentionImpl : torch::nn::Module {
  MultiHeadAttentionImpl(int64_t embed_dim, int64_t heads);
  // query [N, L, E], key_value [N, S, E]; bias [H, L, S] (added to the logits, -inf masks);
  // key_padding_mask [N, S] bool, true = ignore that key. Returns [N, L, E]; when `weights`
  // is given it receives the attention probabilities [N, H, L, S].
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key_value,
                        const torch::Tensor& bias = {}, const torch::Tensor& key_padding_mask = {},
                        torch::Tensor* weights = nullptr);

  int64_t embed_dim, heads, head_dim;
  torch::nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, out{nullptr};
};
TORCH_MODULE(MultiHeadAttention);

// A learned bias per head and relative offset j - i, clipped to [-max_distance, max_distance]
// (the LDA-style denoiser's relative position bias). forward(L, S) -> [H, L, S].
struct RelativePositionBiasImpl : torch::nn::Module {
  RelativePositionBiasImpl(int64_t heads, int64_t max_distance);
  torch::Tensor forward(int64_t length_q, int64_t length_k);
  int64_t heads, max_distance;
  torch::Tensor table;  // [H, 2 * max_distance + 1]
};
TORCH_MODULE(RelativePositionBias);

// DiffSpeaker/FaceFormer's periodic bidirectional bias: -slope_h * floor(|i - j| / period),
// with ALiBi's geometric slopes per head. [H, L, S]; not learned.
torch::Tensor PeriodicBias(int64_t heads, int64_t length_q, int64_t length_k, int64_t period);

}  // namespace duet::gen
