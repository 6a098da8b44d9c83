// The autograd ops of act_norm.h: ActLayerNorm over the row kernels (norm_rows.h), the dense
// layers and the whole MLP over row blocks (dense_blocks.h's kernels, then the row kernels while
// the block is in L1).
#include "learner/nets/act_norm.h"

#include <ATen/record_function.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "learner/nets/dense_blocks.h"
#include "learner/nets/norm_rows.h"

namespace macmappo::learner {
namespace {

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

// ---- Linear, then activation + LayerNorm, in cache-sized row blocks (DenseActLayerNorm) ----

// The layer's shapes: x [G, R, K] (or [R, K] with G = 1), weight [G, O, K], bias, w, b [G, O].
struct DenseShape {
  int64_t groups, rows, in, out;
};

// A dense layer over row blocks; kNorm: with the activation + LayerNorm after it (w, b its affine),
// else the plain Linear (w, b undefined).
template <bool kNorm>
class DenseFn : public torch::autograd::Function<DenseFn<kNorm>> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x_in,
                               const torch::Tensor& weight_in, const torch::Tensor& bias_in, const torch::Tensor& w_in,
                               const torch::Tensor& b_in, int64_t act_code) {
    // `bench update`'s op kinds
    RECORD_FUNCTION(kNorm ? "macmappo::dense_act_layer_norm" : "macmappo::dense_linear", std::vector<c10::IValue>());
    const NormAct act = static_cast<NormAct>(act_code);
    const torch::Tensor x = x_in.contiguous(), weight = weight_in.contiguous(), bias = bias_in.contiguous();
    const torch::Tensor w = kNorm ? w_in.contiguous() : torch::Tensor(), b = kNorm ? b_in.contiguous() : torch::Tensor();
    const DenseShape s{weight.dim() == 3 ? weight.size(0) : 1, x.size(-2), x.size(-1), weight.size(-2)};
    // W^T per group, [G, K, O]: the forward kernel's A operand
    const torch::Tensor wt = weight.transpose(-1, -2).contiguous();
    std::vector<int64_t> shape = x.sizes().vec();
    shape.back() = s.out;
    torch::Tensor y = torch::empty(shape), a = kNorm ? torch::empty(shape) : torch::Tensor();
    torch::Tensor mean = kNorm ? torch::empty({s.groups * s.rows}) : torch::Tensor();
    torch::Tensor rstd = kNorm ? torch::empty({s.groups * s.rows}) : torch::Tensor();
    const BlockKernels full = KernelsFor(s.out, s.in, kBlock);
    const BlockKernels tail = s.rows % kBlock != 0 ? KernelsFor(s.out, s.in, s.rows % kBlock) : BlockKernels{};
    std::vector<float> scratch(kNorm ? static_cast<size_t>(kBlock * s.out) : 0);
    const float *px = x.data_ptr<float>(), *pwt = wt.data_ptr<float>(), *pbias = bias.data_ptr<float>();
    float* py = y.data_ptr<float>();
    for (int64_t g = 0; g < s.groups; ++g) {
      const float* bg = pbias + g * s.out;
      for (int64_t r0 = 0; r0 < s.rows; r0 += kBlock) {
        const int64_t n = std::min(kBlock, s.rows - r0), row = g * s.rows + r0;
        // the product goes to the scratch block (then the norm writes y) or straight to y
        float* z = kNorm ? scratch.data() : py + row * s.out;
        Clocked(g_matmul_s,
                [&] { (n == kBlock ? full : tail).z(pwt + g * s.in * s.out, px + row * s.in, z); });
        ZeroUpper();
        for (int64_t r = 0; r < n; ++r) {
          float* zr = z + r * s.out;
#pragma omp simd
          for (int64_t j = 0; j < s.out; ++j) zr[j] += bg[j];
        }
        if constexpr (kNorm) {
          Clocked(g_rows_s, [&] {
            ForwardRows(z, w.data_ptr<float>() + g * s.out, b.data_ptr<float>() + g * s.out, n, n,
                        s.out, act, py + row * s.out, a.data_ptr<float>() + row * s.out,
                        mean.data_ptr<float>() + row, rstd.data_ptr<float>() + row);
          });
        }
      }
    }
    ctx->saved_data["x"] = x;
    ctx->saved_data["weight"] = weight;
    if constexpr (kNorm) {
      ctx->saved_data["w"] = w;
      ctx->saved_data["a"] = a;
      ctx->saved_data["mean"] = mean;
      ctx->saved_data["rstd"] = rstd;
    }
    ctx->saved_data["act"] = act_code;
    ctx->saved_data["x_grad"] = x_in.requires_grad();
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION(kNorm ? "macmappo::dense_act_layer_norm_backward" : "macmappo::dense_linear_backward",
                    std::vector<c10::IValue>());
    const NormAct act = static_cast<NormAct>(ctx->saved_data["act"].toInt());
    const torch::Tensor x = ctx->saved_data["x"].toTensor(), weight = ctx->saved_data["weight"].toTensor();
    const bool x_grad = ctx->saved_data["x_grad"].toBool();
    const torch::Tensor gy = grads[0].contiguous();
    const DenseShape s{weight.dim() == 3 ? weight.size(0) : 1, x.size(-2), x.size(-1), weight.size(-2)};
    const std::vector<int64_t> affine = weight.sizes().slice(0, weight.dim() - 1).vec();
    // the weight's gradient accumulates transposed ([G, K, O], the kernel's C), then turns
    torch::Tensor gwt = torch::zeros({s.groups, s.in, s.out}), gbias = torch::zeros({s.groups, s.out});
    torch::Tensor gw = kNorm ? torch::zeros(affine) : torch::Tensor(), gb = kNorm ? torch::zeros(affine) : torch::Tensor();
    torch::Tensor gx = x_grad ? torch::empty_like(x) : torch::Tensor();
    torch::Tensor w, a, mean, rstd;
    if constexpr (kNorm) {
      w = ctx->saved_data["w"].toTensor(), a = ctx->saved_data["a"].toTensor();
      mean = ctx->saved_data["mean"].toTensor(), rstd = ctx->saved_data["rstd"].toTensor();
    }
    const BlockKernels full = KernelsFor(s.out, s.in, kBlock);
    const BlockKernels tail = s.rows % kBlock != 0 ? KernelsFor(s.out, s.in, s.rows % kBlock) : BlockKernels{};
    std::vector<float> scratch(kNorm ? static_cast<size_t>(kBlock * s.out) : 0);
    const float *px = x.data_ptr<float>(), *pweight = weight.data_ptr<float>(), *pgy = gy.data_ptr<float>();
    float *pgwt = gwt.data_ptr<float>(), *pgbias = gbias.data_ptr<float>(), *pgx = x_grad ? gx.data_ptr<float>() : nullptr;
    for (int64_t g = 0; g < s.groups; ++g) {
      float* gbg = pgbias + g * s.out;
      for (int64_t r0 = 0; r0 < s.rows; r0 += kBlock) {
        const int64_t n = std::min(kBlock, s.rows - r0), row = g * s.rows + r0;
        const BlockKernels& k = n == kBlock ? full : tail;
        // the gradient of the product: through the norm and activation, or y's own
        const float* gz = pgy + row * s.out;
        if constexpr (kNorm) {
          Clocked(g_rows_s, [&] {
            BackwardRows(gz, a.data_ptr<float>() + row * s.out, mean.data_ptr<float>() + row,
                         rstd.data_ptr<float>() + row, w.data_ptr<float>() + g * s.out, n, n, s.out,
                         act, scratch.data(), gw.data_ptr<float>() + g * s.out,
                         gb.data_ptr<float>() + g * s.out);
          });
          gz = scratch.data();
        }
        for (int64_t r = 0; r < n; ++r) {
          const float* gzr = gz + r * s.out;
#pragma omp simd
          for (int64_t j = 0; j < s.out; ++j) gbg[j] += gzr[j];
        }
        Clocked(g_matmul_s, [&] { k.gw(gz, px + row * s.in, pgwt + g * s.in * s.out); });
        if (x_grad)
          Clocked(g_matmul_s, [&] { k.gx(pweight + g * s.out * s.in, gz, pgx + row * s.in); });
        ZeroUpper();
      }
    }
    const torch::Tensor gweight = gwt.transpose(-1, -2).contiguous().view(weight.sizes());
    return {gx, gweight, gbias.view(affine), gw, gb, torch::Tensor()};
  }
};

// ---- A whole MLP (input LayerNorm, dense layers, head) through the row blocks (MlpBlocks) ----

// The MLP's layout in the parameter list: [feature w, feature b]? then per layer
// [weight, bias, w, b], then [head weight, head bias]; all [..] or all [G, ..].
struct MlpLayout {
  bool feature_norm;
  int64_t layers;
  int64_t groups, rows, in, hidden, out;
  size_t layer_at(int64_t l) const { return (feature_norm ? 2 : 0) + 4 * static_cast<size_t>(l); }
  size_t head_at() const { return layer_at(layers); }
  int64_t layer_in(int64_t l) const { return l == 0 ? in : hidden; }
};

MlpLayout LayoutOf(const torch::Tensor& x, at::TensorList p, bool feature_norm, int64_t layers) {
  MlpLayout m{feature_norm, layers, 1, x.size(-2), x.size(-1), 0, 0};
  const torch::Tensor& w0 = p[m.layer_at(0)];
  m.groups = w0.dim() == 3 ? w0.size(0) : 1;
  m.hidden = w0.size(-2);
  m.out = p[m.head_at()].size(-2);
  return m;
}

// What the forward pass keeps for the backward pass: the input LayerNorm's output, each layer's
// activation and output, every LayerNorm's row statistics.
struct MlpSaved {
  torch::Tensor h0, stats, acts, outs;
};

// The forward pass; into `saved` (all rows) when given, else through one block's scratch (a
// pass without gradients: nothing kept, no memory touched beyond the block's).
torch::Tensor MlpForward(const torch::Tensor& x, const std::vector<torch::Tensor>& p, bool feature_norm, int64_t layers,
                         NormAct act, MlpSaved* saved) {
  const MlpLayout m = LayoutOf(x, p, feature_norm, layers);
  const int64_t G = m.groups, R = m.rows, H = m.hidden, D = m.out, rows = G * R;
  // S: the rows the buffers hold (all of them, or one block's)
  const int64_t S = saved != nullptr ? rows : kBlock;
  torch::Tensor h0 = feature_norm ? torch::empty({S, m.in}) : torch::Tensor();
  torch::Tensor stats = torch::empty({layers + 1, 2, S});
  torch::Tensor acts = torch::empty({layers, S, H}), outs = torch::empty({layers, S, H});
  std::vector<int64_t> shape = x.sizes().vec();
  shape.back() = D;
  torch::Tensor y = torch::empty(shape);
  // W^T per layer and group: the forward kernels' A operands
  std::vector<torch::Tensor> wt;
  for (int64_t l = 0; l <= layers; ++l) wt.push_back(p[l < layers ? m.layer_at(l) : m.head_at()].transpose(-1, -2).contiguous());
  std::vector<BlockKernels> full, tail;
  for (int64_t l = 0; l <= layers; ++l) {
    const int64_t o = l < layers ? H : D, k = m.layer_in(l);
    full.push_back(KernelsFor(o, k, kBlock));
    tail.push_back(R % kBlock != 0 ? KernelsFor(o, k, R % kBlock) : BlockKernels{});
  }
  std::vector<float> z(static_cast<size_t>(kBlock * H)), fn_a(feature_norm ? static_cast<size_t>(kBlock * m.in) : 0);
  float *ps = stats.data_ptr<float>(), *pacts = acts.data_ptr<float>(), *pouts = outs.data_ptr<float>();
  float* ph0 = feature_norm ? h0.data_ptr<float>() : nullptr;
  for (int64_t g = 0; g < G; ++g) {
    for (int64_t r0 = 0; r0 < R; r0 += kBlock) {
      const int64_t n = std::min(kBlock, R - r0), row = g * R + r0, at_row = saved != nullptr ? row : 0;
      const float* cur = x.data_ptr<float>() + row * m.in;
      if (feature_norm) {
        float* out0 = ph0 + at_row * m.in;
        Clocked(g_rows_s, [&] {
          ForwardRows(cur, p[0].data_ptr<float>() + g * m.in, p[1].data_ptr<float>() + g * m.in, n,
                      n, m.in, NormAct::kNone, out0, fn_a.data(), ps + at_row, ps + S + at_row);
        });
        cur = out0;
      }
      for (int64_t l = 0; l < layers; ++l) {
        const size_t at = m.layer_at(l);
        const int64_t k = m.layer_in(l);
        Clocked(g_matmul_s, [&] {
          (n == kBlock ? full : tail)[l].z(wt[l].data_ptr<float>() + g * k * H, cur, z.data());
        });
        ZeroUpper();
        AddBias(z.data(), p[at + 1].data_ptr<float>() + g * H, n, H);
        float* out = pouts + (l * S + at_row) * H;
        float* st = ps + (l + 1) * 2 * S;
        Clocked(g_rows_s, [&] {
          ForwardRows(z.data(), p[at + 2].data_ptr<float>() + g * H,
                      p[at + 3].data_ptr<float>() + g * H, n, n, H, act, out,
                      pacts + (l * S + at_row) * H, st + at_row, st + S + at_row);
        });
        cur = out;
      }
      float* yb = y.data_ptr<float>() + row * D;
      Clocked(g_matmul_s, [&] {
        (n == kBlock ? full : tail)[layers].z(wt[layers].data_ptr<float>() + g * H * D, cur, yb);
      });
      ZeroUpper();
      AddBias(yb, p[m.head_at() + 1].data_ptr<float>() + g * D, n, D);
    }
  }
  if (saved != nullptr) *saved = MlpSaved{h0, stats, acts, outs};
  return y;
}

class MlpFn : public torch::autograd::Function<MlpFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x_in, at::TensorList params_in,
                               bool feature_norm, int64_t layers, int64_t act_code) {
    RECORD_FUNCTION("macmappo::mlp_blocks", std::vector<c10::IValue>());  // `bench update`'s op kinds
    const torch::Tensor x = x_in.contiguous();
    std::vector<torch::Tensor> p;
    for (const torch::Tensor& t : params_in) p.push_back(t.contiguous());
    MlpSaved saved;
    torch::Tensor y = MlpForward(x, p, feature_norm, layers, static_cast<NormAct>(act_code), &saved);
    ctx->saved_data["x"] = x;
    ctx->saved_data["params"] = p;
    if (feature_norm) ctx->saved_data["h0"] = saved.h0;
    ctx->saved_data["stats"] = saved.stats;
    ctx->saved_data["acts"] = saved.acts;
    ctx->saved_data["outs"] = saved.outs;
    ctx->saved_data["feature_norm"] = feature_norm;
    ctx->saved_data["layers"] = layers;
    ctx->saved_data["act"] = act_code;
    ctx->saved_data["x_grad"] = x_in.requires_grad();
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION("macmappo::mlp_blocks_backward", std::vector<c10::IValue>());
    const NormAct act = static_cast<NormAct>(ctx->saved_data["act"].toInt());
    const bool feature_norm = ctx->saved_data["feature_norm"].toBool(), x_grad = ctx->saved_data["x_grad"].toBool();
    const int64_t layers = ctx->saved_data["layers"].toInt();
    const torch::Tensor x = ctx->saved_data["x"].toTensor();
    const std::vector<torch::Tensor> p = ctx->saved_data["params"].toTensorVector();
    const torch::Tensor stats = ctx->saved_data["stats"].toTensor(), acts = ctx->saved_data["acts"].toTensor();
    const torch::Tensor outs = ctx->saved_data["outs"].toTensor();
    const torch::Tensor h0 = feature_norm ? ctx->saved_data["h0"].toTensor() : torch::Tensor();
    const torch::Tensor gy = grads[0].contiguous();
    const MlpLayout m = LayoutOf(x, p, feature_norm, layers);
    const int64_t G = m.groups, R = m.rows, H = m.hidden, D = m.out, rows = G * R;
    // gradients: the products' accumulate transposed ([G, K, O], the kernels' C), then turn
    std::vector<torch::Tensor> g(p.size());
    std::vector<torch::Tensor> gwt(static_cast<size_t>(layers + 1));
    for (size_t k = 0; k < p.size(); ++k) g[k] = torch::zeros_like(p[k]);
    for (int64_t l = 0; l <= layers; ++l) {
      const int64_t o = l < layers ? H : D;
      gwt[l] = torch::zeros({G, m.layer_in(l), o});
    }
    std::vector<BlockKernels> full, tail;
    for (int64_t l = 0; l <= layers; ++l) {
      const int64_t o = l < layers ? H : D, k = m.layer_in(l);
      full.push_back(KernelsFor(o, k, kBlock));
      tail.push_back(R % kBlock != 0 ? KernelsFor(o, k, R % kBlock) : BlockKernels{});
    }
    torch::Tensor gx = x_grad ? torch::empty_like(x) : torch::Tensor();
    const int64_t width = std::max(H, m.in);
    std::vector<float> gh(static_cast<size_t>(kBlock * width)), gz(static_cast<size_t>(kBlock * H));
    std::vector<float> g0(feature_norm ? static_cast<size_t>(kBlock * m.in) : 0);
    const float *ps = stats.data_ptr<float>(), *pacts = acts.data_ptr<float>(), *pouts = outs.data_ptr<float>();
    const float* px = x.data_ptr<float>();
    const float* ph0 = feature_norm ? h0.data_ptr<float>() : nullptr;
    for (int64_t gi = 0; gi < G; ++gi) {
      for (int64_t r0 = 0; r0 < R; r0 += kBlock) {
        const int64_t n = std::min(kBlock, R - r0), row = gi * R + r0;
        const auto& ks = n == kBlock ? full : tail;
        const auto input_of = [&](int64_t l) -> const float* {
          if (l > 0) return pouts + ((l - 1) * rows + row) * H;
          return (feature_norm ? ph0 : px) + row * m.in;
        };
        // the head
        const float* gout = gy.data_ptr<float>() + row * D;
        AddColumnSums(gout, g[m.head_at() + 1].data_ptr<float>() + gi * D, n, D);
        Clocked(g_matmul_s, [&] {
          ks[layers].gw(gout, input_of(layers), gwt[layers].data_ptr<float>() + gi * H * D);
        });
        Clocked(g_matmul_s, [&] {
          ks[layers].gx(p[m.head_at()].data_ptr<float>() + gi * D * H, gout, gh.data());
        });
        ZeroUpper();
        // the layers, last to first: gh holds the gradient of the layer's output
        for (int64_t l = layers - 1; l >= 0; --l) {
          const size_t at = m.layer_at(l);
          const int64_t k = m.layer_in(l);
          const float* st = ps + (l + 1) * 2 * rows;
          Clocked(g_rows_s, [&] {
            BackwardRows(gh.data(), pacts + (l * rows + row) * H, st + row, st + rows + row,
                         p[at + 2].data_ptr<float>() + gi * H, n, n, H, act, gz.data(),
                         g[at + 2].data_ptr<float>() + gi * H,
                         g[at + 3].data_ptr<float>() + gi * H);
          });
          AddColumnSums(gz.data(), g[at + 1].data_ptr<float>() + gi * H, n, H);
          Clocked(g_matmul_s,
                  [&] { ks[l].gw(gz.data(), input_of(l), gwt[l].data_ptr<float>() + gi * k * H); });
          if (l > 0 || feature_norm || x_grad)
            Clocked(g_matmul_s,
                    [&] { ks[l].gx(p[at].data_ptr<float>() + gi * H * k, gz.data(), gh.data()); });
          ZeroUpper();
        }
        // the input LayerNorm (its activation is none: its input is x itself)
        float* gxb = x_grad ? gx.data_ptr<float>() + row * m.in : nullptr;
        if (feature_norm) {
          Clocked(g_rows_s, [&] {
            BackwardRows(gh.data(), px + row * m.in, ps + row, ps + rows + row,
                         p[0].data_ptr<float>() + gi * m.in, n, n, m.in, NormAct::kNone,
                         x_grad ? gxb : g0.data(), g[0].data_ptr<float>() + gi * m.in,
                         g[1].data_ptr<float>() + gi * m.in);
          });
        } else if (x_grad) {
          std::copy(gh.data(), gh.data() + n * m.in, gxb);
        }
      }
    }
    for (int64_t l = 0; l <= layers; ++l) {
      const size_t at = l < layers ? m.layer_at(l) : m.head_at();
      g[at] = gwt[l].transpose(-1, -2).contiguous().view(p[at].sizes());
    }
    torch::autograd::tensor_list out{gx};
    out.insert(out.end(), g.begin(), g.end());
    out.insert(out.end(), {torch::Tensor(), torch::Tensor(), torch::Tensor()});
    return out;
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


torch::Tensor DenseActLayerNorm(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                const torch::Tensor& w, const torch::Tensor& b, NormAct act) {
  CheckDenseShapes("DenseActLayerNorm", x, weight, bias, {w, b});
  if (!BlockKernelsFor(x, weight)) return ActLayerNorm(DenseLinear(x, weight, bias), w, b, act);
  return DenseFn<true>::apply(x, weight, bias, w, b, static_cast<int64_t>(act));
}




torch::Tensor DenseLinear(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  CheckDenseShapes("DenseLinear", x, weight, bias, {});
  if (!BlockKernelsFor(x, weight)) {
    // no JIT code for this CPU (or nothing to compute): LibTorch's product
    return weight.dim() == 3 ? torch::baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))
                             : torch::addmm(bias, x, weight.t());
  }
  // no affine: two empty tensors in its place (autograd takes no undefined input)
  const torch::Tensor none = torch::empty({0});
  return DenseFn<false>::apply(x, weight, bias, none, none, static_cast<int64_t>(NormAct::kNone));
}

}  // namespace macmappo::learner

namespace macmappo::learner {

torch::Tensor MlpBlocks(const torch::Tensor& x, const std::vector<torch::Tensor>& params, bool feature_norm,
                        int64_t layers, NormAct act) {
  const size_t expect = (feature_norm ? 2 : 0) + 4 * static_cast<size_t>(layers) + 2;
  if (layers < 1 || params.size() != expect) {
    throw std::invalid_argument("MlpBlocks: " + std::to_string(params.size()) + " parameters for " +
                                std::to_string(layers) + " layers" + (feature_norm ? " with" : " without") +
                                " an input LayerNorm (it needs " + std::to_string(expect) + ")");
  }
  // each layer checked as DenseActLayerNorm / DenseLinear check theirs, on its input's shape
  std::vector<int64_t> shape = x.sizes().vec();
  const size_t first = feature_norm ? 2 : 0;
  if (feature_norm) {
    // [K], or [G, K] with grouped weights [G, O, K]
    std::vector<int64_t> fn = params[first].sizes().slice(0, std::max<int64_t>(0, params[first].dim() - 2)).vec();
    fn.push_back(x.size(-1));
    if (params[0].sizes() != c10::IntArrayRef(fn) || params[1].sizes() != params[0].sizes()) {
      throw std::invalid_argument("MlpBlocks: the input LayerNorm's w, b " + c10::str(params[0].sizes()) + ", " +
                                  c10::str(params[1].sizes()) + " for x " + c10::str(x.sizes()));
    }
  }
  bool kernels = true;
  for (int64_t l = 0; l <= layers; ++l) {
    const size_t at = first + 4 * static_cast<size_t>(l);
    const torch::Tensor probe = torch::zeros({1}).expand(shape);  // the layer's input shape, no storage
    if (l < layers) {
      CheckDenseShapes("MlpBlocks", probe, params[at], params[at + 1], {params[at + 2], params[at + 3]});
    } else {
      CheckDenseShapes("MlpBlocks", probe, params[at], params[at + 1], {});
    }
    kernels = kernels && BlockKernelsFor(probe, params[at]);
    shape.back() = params[at].size(-2);
  }
  if (!kernels) {  // layer by layer (LibTorch's products where libxsmm has no kernel)
    torch::Tensor h = feature_norm ? ActLayerNorm(x, params[0], params[1], NormAct::kNone) : x;
    for (int64_t l = 0; l < layers; ++l) {
      const size_t at = first + 4 * static_cast<size_t>(l);
      h = DenseActLayerNorm(h, params[at], params[at + 1], params[at + 2], params[at + 3], act);
    }
    const size_t head = first + 4 * static_cast<size_t>(layers);
    return DenseLinear(h, params[head], params[head + 1]);
  }
  if (!torch::GradMode::is_enabled()) {  // no gradient wanted: the forward pass alone, nothing kept
    RECORD_FUNCTION("macmappo::mlp_blocks", std::vector<c10::IValue>());
    std::vector<torch::Tensor> p;
    for (const torch::Tensor& t : params) p.push_back(t.contiguous());
    return MlpForward(x.contiguous(), p, feature_norm, layers, act, nullptr);
  }
  return MlpFn::apply(x, at::TensorList(params), feature_norm, layers, static_cast<int64_t>(act));
}

}  // namespace macmappo::learner
