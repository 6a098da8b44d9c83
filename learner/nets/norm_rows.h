// The row kernels of activation + LayerNorm (internal to learner/nets; act_norm.h is the API):
// plain loops over a row that GCC vectorizes (`omp simd`: the row sums as vector reductions, the
// selects as blends; norm_rows.cc is compiled with -fopenmp-simd), ForwardRows and BackwardRows
// built for AVX-512 (x86-64-v4), AVX2 (x86-64-v3) and plain x86-64, chosen at load time by the
// CPU. Rows are of width h, in groups of `per_group` rows that share an affine (w, b: [groups, h]).
// Thread-safe: they touch only their arguments.
#pragma once

#include <cstdint>

#include "common/target_clones.h"
#include "learner/nets/norm_act.h"

namespace macmappo::learner {

// y = LN(act(z)) * w[g] + b[g] row by row (row r in group r / per_group); keeps act(z) in `a` and
// each row's mean and 1 / std in mean_out, rstd_out for the backward pass (torch::nn::LayerNorm's
// biased variance, eps 1e-5).
void ForwardRows(const float* __restrict z, const float* __restrict w, const float* __restrict b, int64_t rows,
                 int64_t per_group, int64_t h, NormAct act, float* __restrict y, float* __restrict a,
                 float* __restrict mean_out, float* __restrict rstd_out);

// The gradients of z (into gz) and of w and b (added into gw, gb over each group's rows) from gy,
// with what ForwardRows kept.
void BackwardRows(const float* __restrict gy, const float* __restrict a, const float* __restrict mean,
                  const float* __restrict rstd, const float* __restrict w, int64_t rows, int64_t per_group, int64_t h,
                  NormAct act, float* __restrict gz, float* __restrict gw, float* __restrict gb);

// The bias rows of a dense block, inlined into the block loops (act_norm.cc, compiled with
// -fopenmp-simd too).
// add bias[j] to every row of a block
MACMAPPO_INLINE void AddBias(float* __restrict z, const float* __restrict bias, int64_t n, int64_t o) {
  for (int64_t r = 0; r < n; ++r) {
    float* zr = z + r * o;
#pragma omp simd
    for (int64_t j = 0; j < o; ++j) zr[j] += bias[j];
  }
}

// gbias[j] += the column sums of a block
MACMAPPO_INLINE void AddColumnSums(const float* __restrict g, float* __restrict gbias, int64_t n, int64_t o) {
  for (int64_t r = 0; r < n; ++r) {
    const float* gr = g + r * o;
#pragma omp simd
    for (int64_t j = 0; j < o; ++j) gbias[j] += gr[j];
  }
}

}  // namespace macmappo::learner
