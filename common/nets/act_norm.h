// Activation then LayerNorm as one autograd op (issue 24): y = LN(act(z)) * w + b over the last
// dim, forward and backward each one pass over the rows in place of LibTorch's separate
// activation, layer_norm and affine kernels (and their backward kernels). The rows may come in
// G groups with their own affine (a critic ensemble's members): z [G * R, H] (or [G, R, H]),
// w and b [G, H]; G = 1 with w and b [H]. LayerNorm as torch::nn::LayerNorm: biased variance,
// eps 1e-5.
#pragma once

#include <torch/torch.h>

namespace macmappo::common {

enum class NormAct { kNone, kTanh, kRelu };

// Differentiable in z, w and b; z float32, any leading shape whose row count is a multiple of G.
torch::Tensor ActLayerNorm(const torch::Tensor& z, const torch::Tensor& w, const torch::Tensor& b, NormAct act);

}  // namespace macmappo::common
