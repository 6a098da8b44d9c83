#include "common/nets/act_norm.h"

#include <ATen/record_function.h>
#include <Eigen/Core>

#include <cmath>
#include <stdexcept>
#include <string>

namespace macmappo::common {
namespace {

constexpr float kEps = 1e-5f;  // torch::nn::LayerNorm's default

using Row = Eigen::Map<Eigen::ArrayXf>;
using ConstRow = Eigen::Map<const Eigen::ArrayXf>;

// act(z) of one row into `a` (Eigen's vectorized tanh).
void Activate(const float* z, float* a, int64_t h, NormAct act) {
  switch (act) {
    case NormAct::kNone: Row(a, h) = ConstRow(z, h); break;
    case NormAct::kTanh: Row(a, h) = ConstRow(z, h).tanh(); break;
    case NormAct::kRelu: Row(a, h) = ConstRow(z, h).max(0.0f); break;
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
    torch::Tensor y = torch::empty_like(z), a = torch::empty_like(z), xhat = torch::empty_like(z);
    torch::Tensor rstd = torch::empty({rows});
    const float *pz = z.data_ptr<float>(), *pw = w.data_ptr<float>(), *pb = b.data_ptr<float>();
    float *py = y.data_ptr<float>(), *pa = a.data_ptr<float>(), *px = xhat.data_ptr<float>(), *pr = rstd.data_ptr<float>();
    for (int64_t r = 0; r < rows; ++r) {
      const int64_t g = r / per_group, o = r * h;
      Activate(pz + o, pa + o, h, act);
      const ConstRow ar(pa + o, h);
      const float mean = ar.sum() / static_cast<float>(h);
      const float var = (ar - mean).square().sum() / static_cast<float>(h);
      const float rs = 1.0f / std::sqrt(var + kEps);
      Row xr(px + o, h);
      xr = (ar - mean) * rs;
      Row(py + o, h) = xr * ConstRow(pw + g * h, h) + ConstRow(pb + g * h, h);
      pr[r] = rs;
    }
    ctx->saved_data["a"] = a;
    ctx->saved_data["xhat"] = xhat;
    ctx->saved_data["rstd"] = rstd;
    ctx->saved_data["w"] = w;
    ctx->saved_data["act"] = act_code;
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION("macmappo::act_layer_norm_backward", std::vector<c10::IValue>());
    const NormAct act = static_cast<NormAct>(ctx->saved_data["act"].toInt());
    const torch::Tensor a = ctx->saved_data["a"].toTensor(), xhat = ctx->saved_data["xhat"].toTensor();
    const torch::Tensor rstd = ctx->saved_data["rstd"].toTensor(), w = ctx->saved_data["w"].toTensor();
    const torch::Tensor gy = grads[0].contiguous();
    const int64_t h = a.size(-1), rows = a.numel() / h, groups = w.dim() == 1 ? 1 : w.size(0);
    const int64_t per_group = rows / groups;
    torch::Tensor gz = torch::empty_like(a), gw = torch::zeros_like(w), gb = torch::zeros_like(w);
    const float *pa = a.data_ptr<float>(), *px = xhat.data_ptr<float>(), *pr = rstd.data_ptr<float>();
    const float *pw = w.data_ptr<float>(), *pg = gy.data_ptr<float>();
    float *pgz = gz.data_ptr<float>(), *pgw = gw.data_ptr<float>(), *pgb = gb.data_ptr<float>();
    Eigen::ArrayXf gx(h);
    for (int64_t r = 0; r < rows; ++r) {
      const int64_t g = r / per_group, o = r * h;
      const ConstRow gyr(pg + o, h), xr(px + o, h);
      Row(pgw + g * h, h) += gyr * xr;
      Row(pgb + g * h, h) += gyr;
      gx = gyr * ConstRow(pw + g * h, h);  // gradient of xhat
      const float m1 = gx.sum() / static_cast<float>(h), m2 = (gx * xr).sum() / static_cast<float>(h);
      gx = (gx - m1 - xr * m2) * pr[r];      // gradient of act(z)
      Row out(pgz + o, h);
      const ConstRow ar(pa + o, h);
      switch (act) {
        case NormAct::kNone: out = gx; break;
        case NormAct::kTanh: out = gx * (1.0f - ar.square()); break;
        case NormAct::kRelu: out = (ar > 0.0f).select(gx, 0.0f); break;
      }
    }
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
