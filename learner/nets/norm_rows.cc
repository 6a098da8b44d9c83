#include "learner/nets/norm_rows.h"

#include <cmath>

#include "common/target_clones.h"
#include "learner/nets/tanh_rows.h"

namespace macmappo::learner {
namespace {

constexpr float kEps = 1e-5f;  // torch::nn::LayerNorm's default

// Row sums as trees over 16 lanes: GCC ends an `omp simd` reduction with the lanes added one
// after another (16 dependent adds, the row's critical path: measured 60% of the forward rows'
// time); here each 16-wide chunk adds into one vector and its halves are added pairwise.
typedef float V16 __attribute__((vector_size(64)));
typedef float V8 __attribute__((vector_size(32)));
typedef float V4 __attribute__((vector_size(16)));

MACMAPPO_INLINE V16 Load16(const float* p) {
  V16 v;
  __builtin_memcpy(&v, p, sizeof(v));
  return v;
}

MACMAPPO_INLINE float Reduce16(V16 v) {
  const V8 a = __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7) +
               __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15);
  const V4 b = __builtin_shufflevector(a, a, 0, 1, 2, 3) + __builtin_shufflevector(a, a, 4, 5, 6, 7);
  return (b[0] + b[2]) + (b[1] + b[3]);
}

// sum of x - shift and of (x - shift)^2 over a row of h
MACMAPPO_INLINE void ShiftedSums(const float* __restrict x, int64_t h, float shift, float* sum, float* squares) {
  V16 s = {}, q = {};
  int64_t j = 0;
  for (; j + 16 <= h; j += 16) {
    const V16 d = Load16(x + j) - shift;
    s += d;
    q += d * d;
  }
  float st = 0.0f, qt = 0.0f;
  for (; j < h; ++j) {
    const float d = x[j] - shift;
    st += d;
    qt += d * d;
  }
  *sum = Reduce16(s) + st;
  *squares = Reduce16(q) + qt;
}

// act(z) into a over n values (tanh: tanh_rows.cc)
template <NormAct kAct>
MACMAPPO_INLINE void Activate(const float* __restrict z, float* __restrict a, int64_t n) {
  if constexpr (kAct == NormAct::kTanh) {
    TanhValues(z, a, n);
  } else {
#pragma omp simd
    for (int64_t j = 0; j < n; ++j) a[j] = kAct == NormAct::kRelu ? (z[j] > 0.0f ? z[j] : 0.0f) : z[j];
  }
}

constexpr int64_t kChunk = 64;  // rows whose statistics are taken together

// y = LN(act(z)) * w[g] + b[g] row by row (row r in group r / per_group); keeps act(z) in `a`
// and each row's mean and 1 / std for the backward pass. The mean and variance in one pass,
// shifted by the row's first value (no cancellation where the mean is far from 0). In chunks of
// rows, in three phases: every row's activation and sums (rows independent, so the CPU overlaps
// one row's sums with the next row's activation), the statistics of all rows at once (vector
// sqrt and division), then every row's normalization.
template <NormAct kAct>
MACMAPPO_INLINE void ForwardRowsOf(const float* __restrict z, const float* __restrict w, const float* __restrict b,
                                   int64_t rows, int64_t per_group, int64_t h, float* __restrict y,
                                   float* __restrict a, float* __restrict mean_out, float* __restrict rstd_out) {
  const float inv_h = 1.0f / static_cast<float>(h);
  float shift[kChunk], sum[kChunk], squares[kChunk];
  for (int64_t r0 = 0; r0 < rows; r0 += kChunk) {
    const int64_t n = std::min(kChunk, rows - r0);
    Activate<kAct>(z + r0 * h, a + r0 * h, n * h);
    for (int64_t k = 0; k < n; ++k) {
      const int64_t o = (r0 + k) * h;
      shift[k] = a[o];
      ShiftedSums(a + o, h, shift[k], &sum[k], &squares[k]);
    }
    float* mu = mean_out + r0;
    float* rs = rstd_out + r0;
#pragma omp simd
    for (int64_t k = 0; k < n; ++k) {
      const float d = sum[k] * inv_h;
      const float var = std::max(0.0f, squares[k] * inv_h - d * d);
      mu[k] = shift[k] + d;
      rs[k] = 1.0f / std::sqrt(var + kEps);
    }
    for (int64_t k = 0; k < n; ++k) {
      const int64_t r = r0 + k, o = r * h;
      const float *wg = w + (r / per_group) * h, *bg = b + (r / per_group) * h, *ar = a + o;
      const float m = mu[k], sd = rs[k];
      float* yr = y + o;
#pragma omp simd
      for (int64_t j = 0; j < h; ++j) yr[j] = (ar[j] - m) * sd * wg[j] + bg[j];
    }
  }
}


MACMAPPO_INLINE void Store16(float* p, V16 v) { __builtin_memcpy(p, &v, sizeof(v)); }

// The gradients of z, w and b from gy, row by row (gw and gb accumulate over each group's rows).
// In chunks of rows: every row's first pass (the affine's gradients and the two sums the
// normalization's gradient needs; rows independent but for gw and gb), then every row's second.
template <NormAct kAct>
MACMAPPO_INLINE void BackwardRowsOf(const float* __restrict gy, const float* __restrict a,
                                    const float* __restrict mean, const float* __restrict rstd,
                                    const float* __restrict w, int64_t rows, int64_t per_group, int64_t h,
                                    float* __restrict gz, float* __restrict gw, float* __restrict gb) {
  const float inv_h = 1.0f / static_cast<float>(h);
  float m1[kChunk], m2[kChunk];
  for (int64_t r0 = 0; r0 < rows; r0 += kChunk) {
    const int64_t n = std::min(kChunk, rows - r0);
    for (int64_t k = 0; k < n; ++k) {
      const int64_t r = r0 + k, o = r * h, go = (r / per_group) * h;
      const float mu = mean[r], rs = rstd[r];
      const float *gr = gy + o, *ar = a + o, *wg = w + go;
      float *gwg = gw + go, *gbg = gb + go;
      // xhat = (a - mean) rs; the gradient of xhat is gx = gy w: its mean, and its mean times xhat
      V16 s1 = {}, s2 = {};
      int64_t j = 0;
      for (; j + 16 <= h; j += 16) {
        const V16 g = Load16(gr + j), xh = (Load16(ar + j) - mu) * rs, gx = g * Load16(wg + j);
        Store16(gwg + j, Load16(gwg + j) + g * xh);
        Store16(gbg + j, Load16(gbg + j) + g);
        s1 += gx;
        s2 += gx * xh;
      }
      float t1 = 0.0f, t2 = 0.0f;
      for (; j < h; ++j) {
        const float xh = (ar[j] - mu) * rs, gx = gr[j] * wg[j];
        gwg[j] += gr[j] * xh;
        gbg[j] += gr[j];
        t1 += gx;
        t2 += gx * xh;
      }
      m1[k] = (Reduce16(s1) + t1) * inv_h;
      m2[k] = (Reduce16(s2) + t2) * inv_h;
    }
    for (int64_t k = 0; k < n; ++k) {
      const int64_t r = r0 + k, o = r * h;
      const float mu = mean[r], rs = rstd[r], c1 = m1[k], c2 = m2[k];
      const float *gr = gy + o, *ar = a + o, *wg = w + (r / per_group) * h;
      float* gzr = gz + o;
#pragma omp simd
      for (int64_t j = 0; j < h; ++j) {
        const float xh = (ar[j] - mu) * rs;
        const float d = (gr[j] * wg[j] - c1 - xh * c2) * rs;
        gzr[j] = kAct == NormAct::kTanh ? d * (1.0f - ar[j] * ar[j]) : kAct == NormAct::kRelu ? (ar[j] > 0.0f ? d : 0.0f) : d;
      }
    }
  }
}

}  // namespace

MACMAPPO_TARGET_CLONES("arch=x86-64-v4", "arch=x86-64-v3", "default")
void ForwardRows(const float* __restrict z, const float* __restrict w, const float* __restrict b, int64_t rows,
                 int64_t per_group, int64_t h, NormAct act, float* __restrict y, float* __restrict a,
                 float* __restrict mean_out, float* __restrict rstd_out) {
  switch (act) {
    case NormAct::kTanh: ForwardRowsOf<NormAct::kTanh>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
    case NormAct::kRelu: ForwardRowsOf<NormAct::kRelu>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
    case NormAct::kNone: ForwardRowsOf<NormAct::kNone>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
  }
}

MACMAPPO_TARGET_CLONES("arch=x86-64-v4", "arch=x86-64-v3", "default")
void BackwardRows(const float* __restrict gy, const float* __restrict a, const float* __restrict mean,
                  const float* __restrict rstd, const float* __restrict w, int64_t rows, int64_t per_group, int64_t h,
                  NormAct act, float* __restrict gz, float* __restrict gw, float* __restrict gb) {
  switch (act) {
    case NormAct::kTanh: BackwardRowsOf<NormAct::kTanh>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
    case NormAct::kRelu: BackwardRowsOf<NormAct::kRelu>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
    case NormAct::kNone: BackwardRowsOf<NormAct::kNone>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
  }
}

}  // namespace macmappo::learner
