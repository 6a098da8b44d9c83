#include "common/nets/act_norm.h"

#include <ATen/record_function.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace macmappo::common {
namespace {

constexpr float kEps = 1e-5f;  // torch::nn::LayerNorm's default

// The row kernels are plain loops over a row that GCC vectorizes (`omp simd`: the row sums as
// vector reductions, the selects as blends; compiled with -fopenmp-simd), built for AVX-512
// (x86-64-v4), AVX2 (x86-64-v3) and plain x86-64, chosen at load time by the CPU.
#define MACMAPPO_INLINE inline __attribute__((always_inline))

// tanh as Eigen's float tanh (Eigen/src/Core/MathFunctionsImpl.h): a 13/6 rational function of
// x clamped to +-7.905, x itself for |x| < 0.0004.
MACMAPPO_INLINE float Tanh(float x) {
  constexpr float kClamp = 7.90531110763549805f, kTiny = 0.0004f;
  float c = x > kClamp ? kClamp : x;
  c = c < -kClamp ? -kClamp : c;
  const float x2 = c * c;
  float p = x2 * -2.76076847742355e-16f + 2.00018790482477e-13f;
  p = x2 * p + -8.60467152213735e-11f;
  p = x2 * p + 5.12229709037114e-08f;
  p = x2 * p + 1.48572235717979e-05f;
  p = x2 * p + 6.37261928875436e-04f;
  p = x2 * p + 4.89352455891786e-03f;
  p = c * p;
  float q = x2 * 1.19825839466702e-06f + 1.18534705686654e-04f;
  q = x2 * q + 2.26843463243900e-03f;
  q = x2 * q + 4.89352518554385e-03f;
  const float t = p / q;
  return (x < kTiny && x > -kTiny) ? x : t;
}

// act(z) into a over one row; returns the row's sum
template <NormAct kAct>
MACMAPPO_INLINE float ActivateRow(const float* __restrict z, float* __restrict a, int64_t h) {
  float s = 0.0f;
#pragma omp simd reduction(+ : s)
  for (int64_t j = 0; j < h; ++j) {
    const float v = kAct == NormAct::kTanh ? Tanh(z[j]) : kAct == NormAct::kRelu ? (z[j] > 0.0f ? z[j] : 0.0f) : z[j];
    a[j] = v;
    s += v;
  }
  return s;
}

// y = LN(act(z)) * w[g] + b[g] row by row (row r in group r / per_group); keeps act(z) in `a`
// and each row's mean and 1 / std for the backward pass.
template <NormAct kAct>
MACMAPPO_INLINE void ForwardRowsOf(const float* __restrict z, const float* __restrict w, const float* __restrict b,
                                   int64_t rows, int64_t per_group, int64_t h, float* __restrict y,
                                   float* __restrict a, float* __restrict mean_out, float* __restrict rstd_out) {
  const float inv_h = 1.0f / static_cast<float>(h);
  for (int64_t r = 0; r < rows; ++r) {
    const int64_t o = r * h;
    const float *wg = w + (r / per_group) * h, *bg = b + (r / per_group) * h;
    const float* ar = a + o;
    const float mean = ActivateRow<kAct>(z + o, a + o, h) * inv_h;
    float var = 0.0f;
#pragma omp simd reduction(+ : var)
    for (int64_t j = 0; j < h; ++j) var += (ar[j] - mean) * (ar[j] - mean);
    const float rs = 1.0f / std::sqrt(var * inv_h + kEps);
    float* yr = y + o;
#pragma omp simd
    for (int64_t j = 0; j < h; ++j) yr[j] = (ar[j] - mean) * rs * wg[j] + bg[j];
    mean_out[r] = mean;
    rstd_out[r] = rs;
  }
}

__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
void ForwardRows(const float* __restrict z, const float* __restrict w, const float* __restrict b, int64_t rows,
                 int64_t per_group, int64_t h, NormAct act, float* __restrict y, float* __restrict a,
                 float* __restrict mean_out, float* __restrict rstd_out) {
  switch (act) {
    case NormAct::kTanh: ForwardRowsOf<NormAct::kTanh>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
    case NormAct::kRelu: ForwardRowsOf<NormAct::kRelu>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
    case NormAct::kNone: ForwardRowsOf<NormAct::kNone>(z, w, b, rows, per_group, h, y, a, mean_out, rstd_out); break;
  }
}

// The gradients of z, w and b from gy, row by row (gw and gb accumulate over each group's rows).
template <NormAct kAct>
MACMAPPO_INLINE void BackwardRowsOf(const float* __restrict gy, const float* __restrict a,
                                    const float* __restrict mean, const float* __restrict rstd,
                                    const float* __restrict w, int64_t rows, int64_t per_group, int64_t h,
                                    float* __restrict gz, float* __restrict gw, float* __restrict gb) {
  const float inv_h = 1.0f / static_cast<float>(h);
  for (int64_t r = 0; r < rows; ++r) {
    const int64_t o = r * h, go = (r / per_group) * h;
    const float mu = mean[r], rs = rstd[r];
    const float *gr = gy + o, *ar = a + o, *wg = w + go;
    float *gwg = gw + go, *gbg = gb + go, *gzr = gz + o;
    // xhat = (a - mean) rs; the gradient of xhat is gx = gy w: its mean, and its mean times xhat
    float s1 = 0.0f, s2 = 0.0f;
#pragma omp simd reduction(+ : s1, s2)
    for (int64_t j = 0; j < h; ++j) {
      const float xh = (ar[j] - mu) * rs, gx = gr[j] * wg[j];
      gwg[j] += gr[j] * xh;
      gbg[j] += gr[j];
      s1 += gx;
      s2 += gx * xh;
    }
    const float m1 = s1 * inv_h, m2 = s2 * inv_h;
#pragma omp simd
    for (int64_t j = 0; j < h; ++j) {
      const float xh = (ar[j] - mu) * rs;
      const float d = (gr[j] * wg[j] - m1 - xh * m2) * rs;
      gzr[j] = kAct == NormAct::kTanh ? d * (1.0f - ar[j] * ar[j]) : kAct == NormAct::kRelu ? (ar[j] > 0.0f ? d : 0.0f) : d;
    }
  }
}

__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
void BackwardRows(const float* __restrict gy, const float* __restrict a, const float* __restrict mean,
                  const float* __restrict rstd, const float* __restrict w, int64_t rows, int64_t per_group, int64_t h,
                  NormAct act, float* __restrict gz, float* __restrict gw, float* __restrict gb) {
  switch (act) {
    case NormAct::kTanh: BackwardRowsOf<NormAct::kTanh>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
    case NormAct::kRelu: BackwardRowsOf<NormAct::kRelu>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
    case NormAct::kNone: BackwardRowsOf<NormAct::kNone>(gy, a, mean, rstd, w, rows, per_group, h, gz, gw, gb); break;
  }
}

class ActLayerNormFn : public torch::autograd::Function<ActLayerNormFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& z_in,
                               const torch::Tensor& w_in, const torch::Tensor& b_in, int64_t act_code) {
    RECORD_FUNCTION("macmappo::act_layer_norm", std::vector<c10::IValue>());  // `bench update`'s op kinds
    const NormAct act = static_cast<NormAct>(act_code);
    const int64_t h = z_in.size(-1);
    const torch::Tensor z = z_in.contiguous(), w = w_in.contiguous(), b = b_in.contiguous();
    const int64_t rows = z.numel() / h, groups = w.dim() == 1 ? 1 : w.size(0);
    const int64_t per_group = rows / groups;
    torch::Tensor y = torch::empty_like(z), a = torch::empty_like(z);
    torch::Tensor mean = torch::empty({rows}), rstd = torch::empty({rows});
    ForwardRows(z.data_ptr<float>(), w.data_ptr<float>(), b.data_ptr<float>(), rows, per_group, h, act,
                y.data_ptr<float>(), a.data_ptr<float>(), mean.data_ptr<float>(), rstd.data_ptr<float>());
    ctx->saved_data["a"] = a;
    ctx->saved_data["mean"] = mean;
    ctx->saved_data["rstd"] = rstd;
    ctx->saved_data["w"] = w;
    ctx->saved_data["act"] = act_code;
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION("macmappo::act_layer_norm_backward", std::vector<c10::IValue>());
    const NormAct act = static_cast<NormAct>(ctx->saved_data["act"].toInt());
    const torch::Tensor a = ctx->saved_data["a"].toTensor(), mean = ctx->saved_data["mean"].toTensor();
    const torch::Tensor rstd = ctx->saved_data["rstd"].toTensor(), w = ctx->saved_data["w"].toTensor();
    const torch::Tensor gy = grads[0].contiguous();
    const int64_t h = a.size(-1), rows = a.numel() / h, groups = w.dim() == 1 ? 1 : w.size(0);
    torch::Tensor gz = torch::empty_like(a), gw = torch::zeros_like(w), gb = torch::zeros_like(w);
    BackwardRows(gy.data_ptr<float>(), a.data_ptr<float>(), mean.data_ptr<float>(), rstd.data_ptr<float>(),
                 w.data_ptr<float>(), rows, rows / groups, h, act, gz.data_ptr<float>(), gw.data_ptr<float>(),
                 gb.data_ptr<float>());
    return {gz.view(grads[0].sizes()), gw, gb, torch::Tensor()};
  }
};

}  // namespace

torch::Tensor ActLayerNorm(const torch::Tensor& z, const torch::Tensor& w, const torch::Tensor& b, NormAct act) {
  const int64_t h = z.size(-1);
  const int64_t groups = w.dim() == 1 ? 1 : w.size(0);
  const bool shapes = z.scalar_type() == torch::kFloat32 && w.scalar_type() == torch::kFloat32 &&
                      b.sizes() == w.sizes() && w.size(-1) == h && w.dim() <= 2 && (z.numel() / h) % groups == 0;
  if (!shapes) {
    throw std::invalid_argument("ActLayerNorm: z " + c10::str(z.sizes()) + " with w " + c10::str(w.sizes()) + " and b " +
                                c10::str(b.sizes()) + " (float32; w, b [H] or [G, H]; G divides z's rows)");
  }
  return ActLayerNormFn::apply(z, w, b, static_cast<int64_t>(act));
}

}  // namespace macmappo::common
