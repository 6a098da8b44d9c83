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

// A Linear layer, then ActLayerNorm, as one autograd op: y = LN(act(x weight^T + bias)) * w + b.
// x [R, K] with weight [O, K], bias, w, b [O]; or G groups (a critic ensemble's members), x
// [G, R, K] with weight [G, O, K], bias, w, b [G, O]. The rows go through in blocks of 64: each
// block's product (libxsmm's JIT small-matrix kernels), bias, activation and LayerNorm run while
// the block is in L1, and so does the backward pass (the weight's gradient accumulates block by
// block). Where libxsmm has no kernel for the CPU it is LibTorch's product and ActLayerNorm.
torch::Tensor DenseActLayerNorm(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                const torch::Tensor& w, const torch::Tensor& b, NormAct act);

// The Linear layer alone in the same row blocks, x weight^T + bias (shapes as DenseActLayerNorm):
// for the heads, whose few outputs (a value, a waypoint) LibTorch's GEMM computes slowly.
torch::Tensor DenseLinear(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias);

// Off: DenseActLayerNorm and DenseLinear take LibTorch's products (the path of a CPU libxsmm has
// no kernels for), process-wide; for tests that compare the two. On by default.
void UseBlockKernels(bool on);

}  // namespace macmappo::common
