// Activation then LayerNorm as one autograd op: y = LN(act(z)) * w + b over the last
// dim, forward and backward each one pass over the rows in place of LibTorch's separate
// activation, layer_norm and affine kernels (and their backward kernels). The rows may come in
// G groups with their own affine (a critic ensemble's members): z [G * R, H] (or [G, R, H]),
// w and b [G, H]; G = 1 with w and b [H]. LayerNorm as torch::nn::LayerNorm: biased variance,
// eps 1e-5.
#pragma once

#include <torch/torch.h>

#include "learner/nets/norm_act.h"

namespace macmappo::learner {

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

// A whole MLP as one autograd op: an optional input LayerNorm, `layers` x DenseActLayerNorm, and
// a DenseLinear head, each 64-row block through every layer while it is in L1 (forward, then
// backward the same way back), so no layer's output or gradient goes out to memory between
// layers. params: [input w, input b] (feature_norm), then per layer [weight, bias, w, b], then
// [head weight, head bias]; x [R, K] with [O, K] weights, or G groups: x [G, R, K] with
// [G, O, K] weights and [G, O] vectors (the input LayerNorm's [G, K]). Differentiable in x and
// every parameter.
torch::Tensor MlpBlocks(const torch::Tensor& x, const std::vector<torch::Tensor>& params, bool feature_norm,
                        int64_t layers, NormAct act);

// `bench update`'s split of the dense ops (off by default): while on, the dense ops clock their
// products (libxsmm kernels) and their activation + LayerNorm row loops; TakeBlockTimes returns
// the seconds since its last call, process-wide.
struct BlockTimes {
  double matmul_s = 0.0, rows_s = 0.0;
};
void TimeBlocks(bool on);
BlockTimes TakeBlockTimes();

// Off: DenseActLayerNorm, DenseLinear and MlpBlocks take LibTorch's products (the path of a CPU libxsmm has
// no kernels for), process-wide; for tests that compare the two. On by default.
void UseBlockKernels(bool on);

}  // namespace macmappo::learner
