// The block kernels of the dense ops (internal to learner/nets; act_norm.h is the API): libxsmm's
// JIT small-matrix kernels for one layer's three products on a block of rows, the switch that
// turns them off (UseBlockKernels), the clocks of `bench update`'s split (TimeBlocks), and the
// shape checks every dense op makes. Kernels are dispatched once per shape and cached by libxsmm;
// every function here is thread-safe.
#pragma once

#include <libxsmm.h>
#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <vector>

#include "common/target_clones.h"
#include "learner/nets/act_norm.h"

namespace macmappo::learner {

constexpr int64_t kBlock = 64;  // rows per block: the block's z and gradient (64 x 64 floats) stay in L1

// libxsmm's JIT kernels (column-major C = A B, alpha 1) for one layer's three products on a block
// of n rows; any of them null where libxsmm cannot generate code for this CPU.
struct BlockKernels {
  libxsmm_smmfunction z = nullptr;   // z^T [O x n] = W^T-stored [O x K] . x^T [K x n]
  libxsmm_smmfunction gx = nullptr;  // gx^T [K x n] = W-stored [K x O] . gz^T [O x n]
  libxsmm_smmfunction gw = nullptr;  // gWt [O x K] += gz^T [O x n] . (x^T [K x n])^T
};

// The kernels of a layer of `o` outputs and `k` inputs on blocks of `n` rows.
BlockKernels KernelsFor(int64_t o, int64_t k, int64_t n);
// All three kernels exist.
inline bool Complete(const BlockKernels& k) { return k.z != nullptr && k.gx != nullptr && k.gw != nullptr; }
// Whether the block kernels are on and libxsmm has them for this layer (and there are rows).
bool BlockKernelsFor(const torch::Tensor& x, const torch::Tensor& weight);

// libxsmm's kernels leave the upper halves of the vector registers dirty (no vzeroupper): the SSE
// code after them (plain loops, libm) would then pay the AVX-SSE transition on every
// instruction, 10x slower (measured: the actor's loss after a head's kernel). Called after each
// kernel; clears them where the CPU has AVX.
void ZeroUpper();

// `bench update`'s split of the dense ops: while TimeBlocks is on, each product and each row loop
// is clocked into these totals [s].
extern std::atomic<bool> g_time_blocks;
extern std::atomic<double> g_matmul_s, g_rows_s;
template <typename F>
MACMAPPO_INLINE void Clocked(std::atomic<double>& total, F&& f) {
  if (!g_time_blocks.load(std::memory_order_relaxed)) {
    f();
    return;
  }
  const auto t0 = std::chrono::steady_clock::now();
  f();
  total.fetch_add(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                  std::memory_order_relaxed);
}

// The shapes DenseActLayerNorm and DenseLinear take (`affine`: w, b, or none); throws
// std::invalid_argument naming `op` and every shape.
void CheckDenseShapes(const char* op, const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                      const std::vector<torch::Tensor>& affine);

}  // namespace macmappo::learner
