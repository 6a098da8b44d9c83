#include "learner/ppo_loss.h"

#include <ATen/record_function.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace macmappo::learner {

PolicyLossTerms PolicyLoss(const torch::Tensor& new_log_prob, const torch::Tensor& old_log_prob,
                           const torch::Tensor& advantages, double clip) {
  const torch::Tensor ratio = torch::exp(new_log_prob - old_log_prob);
  const torch::Tensor surr1 = ratio * advantages;
  const torch::Tensor surr2 = torch::clamp(ratio, 1.0 - clip, 1.0 + clip) * advantages;
  PolicyLossTerms t;
  t.loss = -torch::min(surr1, surr2).mean();
  // k3 estimator of KL(old || new): (r - 1) - log r, never negative (Schulman, "Approximating
  // KL divergence", 2020); the plain mean(old - new) can be negative on a sample
  const torch::Tensor log_ratio = (new_log_prob - old_log_prob).detach();
  t.approx_kl = ((torch::exp(log_ratio) - 1.0) - log_ratio).mean();
  t.clip_fraction = ((ratio - 1.0).abs() > clip).to(torch::kFloat32).mean().detach();
  return t;
}

torch::Tensor Huber(const torch::Tensor& error, double delta) {
  const torch::Tensor a = error.abs();
  return torch::where(a <= delta, 0.5 * error * error, delta * (a - 0.5 * delta));
}

torch::Tensor ValueLossElements(const torch::Tensor& values, const torch::Tensor& old_values,
                                const torch::Tensor& targets, double clip, bool clip_value,
                                bool use_huber, double huber_delta) {
  const auto loss_of = [&](const torch::Tensor& e) {
    return use_huber ? Huber(e, huber_delta) : 0.5 * e * e;
  };
  const torch::Tensor original = loss_of(targets - values);
  if (!clip_value) return original;
  const torch::Tensor clipped_v = old_values + torch::clamp(values - old_values, -clip, clip);
  const torch::Tensor clipped = loss_of(targets - clipped_v);
  return torch::max(original, clipped);
}

torch::Tensor ValueLoss(const torch::Tensor& values, const torch::Tensor& old_values,
                        const torch::Tensor& targets, double clip, bool clip_value,
                        bool use_huber, double huber_delta) {
  return ValueLossElements(values, old_values, targets, clip, clip_value, use_huber, huber_delta).mean();
}

namespace {

// EnsembleValueLoss as one autograd op: the forward pass computes every element's loss and its
// derivative in v in one loop (the same case split as ValueLossElements: the clipped and the
// unclipped loss, the larger one's gradient, half of each on a tie, as torch::max), the backward
// pass scales the kept derivatives; in place of some twenty elementwise ops and their backward.
class EnsembleValueLossFn : public torch::autograd::Function<EnsembleValueLossFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& values,
                               const torch::Tensor& old_values, const torch::Tensor& targets,
                               const std::vector<int64_t>& rows, double clip, bool clip_value, bool use_huber,
                               double huber_delta) {
    const torch::Tensor v = values.contiguous(), o = old_values.contiguous(), t = targets.contiguous();
    const int64_t m_count = v.size(0), b = v.size(1);
    torch::Tensor out = torch::zeros({m_count}), grad = torch::zeros({m_count, b});
    const float *pv = v.data_ptr<float>(), *po = o.data_ptr<float>(), *pt = t.data_ptr<float>();
    float *pout = out.data_ptr<float>(), *pg = grad.data_ptr<float>();
    const float c = static_cast<float>(clip), delta = static_cast<float>(huber_delta);
    // loss of an error and its derivative in the error
    const auto loss_of = [&](float e, float* de) {
      if (!use_huber || std::abs(e) <= delta) {
        *de = e;
        return 0.5f * e * e;
      }
      *de = e > 0.0f ? delta : -delta;
      return delta * (std::abs(e) - 0.5f * delta);
    };
    for (int64_t m = 0; m < m_count; ++m) {
      if (rows[m] == 0) continue;
      const float w = 1.0f / static_cast<float>(rows[m]);
      double sum = 0.0;
      for (int64_t k = 0; k < rows[m]; ++k) {
        const int64_t i = m * b + k;
        float de = 0.0f;
        float l = loss_of(pt[i] - pv[i], &de);
        float g = -de;  // d/dv of L(t - v)
        if (clip_value) {
          const float d = pv[i] - po[i];
          const float dc = std::min(c, std::max(-c, d));
          float dec = 0.0f;
          const float lc = loss_of(pt[i] - (po[i] + dc), &dec);
          const float gc = (d >= -c && d <= c) ? -dec : 0.0f;
          g = l > lc ? g : l < lc ? gc : 0.5f * (g + gc);
          l = std::max(l, lc);
        }
        sum += l;
        pg[i] = w * g;
      }
      pout[m] = static_cast<float>(sum * w);
    }
    ctx->saved_data["grad"] = grad;
    return out;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const torch::Tensor g = ctx->saved_data["grad"].toTensor();
    return {g * grads[0].unsqueeze(1), torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor(),
            torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

constexpr double kLog2Pi = 1.8378770664093453;  // log(2 pi)

// ActorLoss as one autograd op. The forward pass computes the loss and its derivatives in the
// head outputs and log-stds row by row (double sums); the backward pass scales them. Returns [5]:
// the loss (the only differentiable entry), the surrogate loss, the mean entropy, the k3 KL and
// the clip fraction.
class ActorLossFn : public torch::autograd::Function<ActorLossFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& outputs_in,
                               const torch::Tensor& log_std_in, const torch::Tensor& actions_in,
                               const torch::Tensor& old_in, const torch::Tensor& adv_in,
                               const std::vector<int64_t>& layout, double clip, double entropy_coef) {
    RECORD_FUNCTION("macmappo::actor_loss", std::vector<c10::IValue>());
    const torch::Tensor out = outputs_in.contiguous(), ls = log_std_in.contiguous(), act = actions_in.contiguous();
    const torch::Tensor old = old_in.contiguous(), adv = adv_in.contiguous();
    const int64_t b = out.size(0), d = out.size(1), na = act.size(1), ns = ls.size(0);
    torch::Tensor g_out = torch::empty({b, d}), g_ls = torch::zeros({ns}, torch::kFloat64);
    const float *po = out.data_ptr<float>(), *pls = ls.data_ptr<float>(), *pa = act.data_ptr<float>();
    const float *pold = old.data_ptr<float>(), *padv = adv.data_ptr<float>();
    float* pg = g_out.data_ptr<float>();
    double* pgl = g_ls.data_ptr<double>();
    std::vector<float> inv_std(static_cast<size_t>(ns)), probs(static_cast<size_t>(d));
    // a Gaussian head's entropy per row (it does not depend on the row)
    double gauss_entropy = 0.0;
    for (int64_t j = 0; j < ns; ++j) {
      inv_std[j] = std::exp(-pls[j]);
      gauss_entropy += 0.5 + 0.5 * kLog2Pi + pls[j];
    }
    const float c = static_cast<float>(clip);
    const double inv_b = 1.0 / static_cast<double>(b);
    double sum_surr = 0.0, sum_entropy = 0.0, sum_kl = 0.0, clipped = 0.0;
    for (int64_t i = 0; i < b; ++i) {
      const float* o = po + i * d;
      const float* a = pa + i * na;
      float* g = pg + i * d;
      // pass 1: the log-probability and entropy of the row; the d log p / d output go into g
      double logp = 0.0, entropy = gauss_entropy;
      int64_t col = 0, acol = 0, scol = 0;
      for (size_t h = 0; h < layout.size(); h += 2) {
        const int64_t size = layout[h + 1];
        if (layout[h] == 0) {  // Gaussian
          for (int64_t j = 0; j < size; ++j) {
            const float z = (a[acol + j] - o[col + j]) * inv_std[scol + j];
            logp += -0.5f * z * z - pls[scol + j] - 0.5 * kLog2Pi;
            g[col + j] = z * inv_std[scol + j];
          }
          acol += size, scol += size;
        } else {  // Categorical: log-softmax of the logits
          float mx = o[col];
          for (int64_t j = 1; j < size; ++j) mx = std::max(mx, o[col + j]);
          float se = 0.0f;  // float exp and log, as LibTorch's float log_softmax
          for (int64_t j = 0; j < size; ++j) se += std::exp(o[col + j] - mx);
          const double lse = mx + std::log(se);
          const int64_t k = static_cast<int64_t>(a[acol]);
          if (!(a[acol] >= 0.0f) || k >= size) {
            throw std::invalid_argument("ActorLoss: categorical action " + std::to_string(a[acol]) + " outside 0.." +
                                        std::to_string(size - 1));
          }
          double h_row = 0.0;
          for (int64_t j = 0; j < size; ++j) {
            const double lp = o[col + j] - lse, p = std::exp(static_cast<float>(lp));
            probs[col + j] = static_cast<float>(p);
            h_row -= p * lp;
          }
          logp += o[col + k] - lse;
          // d H / d l_j = -p_j (log p_j + H), kept in probs' slot as the entropy gradient below
          for (int64_t j = 0; j < size; ++j) {
            const double lp = o[col + j] - lse, p = probs[col + j];
            g[col + j] = static_cast<float>((j == k ? 1.0 : 0.0) - p);
            probs[col + j] = static_cast<float>(-p * (lp + h_row));
          }
          entropy += h_row;
          acol += 1;
        }
        col += size;
      }
      // the surrogate: min(r A, clip(r) A), r = exp(log p - old)
      const float log_ratio = static_cast<float>(logp) - pold[i];
      const float r = std::exp(log_ratio), A = padv[i];
      const float rc = std::min(1.0f + c, std::max(1.0f - c, r));
      const float s1 = r * A, s2 = rc * A;
      const float w1 = s1 < s2 ? 1.0f : s1 > s2 ? 0.0f : 0.5f, w2 = 1.0f - w1;
      const float in_range = (r >= 1.0f - c && r <= 1.0f + c) ? 1.0f : 0.0f;
      sum_surr += std::min(s1, s2);
      sum_entropy += entropy;
      sum_kl += (std::exp(log_ratio) - 1.0f) - log_ratio;
      clipped += std::abs(r - 1.0f) > c ? 1.0 : 0.0;
      // d loss / d log p = -(1 / B) d min / d r * r
      const double dl_dlogp = -inv_b * (w1 * A + w2 * A * in_range) * r;
      const double dl_dent = -entropy_coef * inv_b;
      col = 0, scol = 0;
      for (size_t h = 0; h < layout.size(); h += 2) {
        const int64_t size = layout[h + 1];
        if (layout[h] == 0) {
          for (int64_t j = 0; j < size; ++j) {
            // d log p / d ls = z^2 - 1 with z = (x - mean) e^{-ls} = g / e^{-ls}
            const double z = g[col + j] / inv_std[scol + j];
            pgl[scol + j] += dl_dlogp * (z * z - 1.0);
            g[col + j] = static_cast<float>(dl_dlogp * g[col + j]);
          }
          scol += size;
        } else {
          for (int64_t j = 0; j < size; ++j) g[col + j] = static_cast<float>(dl_dlogp * g[col + j] + dl_dent * probs[col + j]);
        }
        col += size;
      }
    }
    // each Gaussian log-std adds 1 to every row's entropy
    for (int64_t j = 0; j < ns; ++j) pgl[j] += -entropy_coef;
    ctx->saved_data["g_out"] = g_out;
    ctx->saved_data["g_ls"] = g_ls.to(torch::kFloat32);
    const double policy_loss = -sum_surr * inv_b, mean_entropy = sum_entropy * inv_b;
    torch::Tensor result = torch::empty({5});
    float* pr = result.data_ptr<float>();
    pr[0] = static_cast<float>(policy_loss - entropy_coef * mean_entropy);
    pr[1] = static_cast<float>(policy_loss);
    pr[2] = static_cast<float>(mean_entropy);
    pr[3] = static_cast<float>(sum_kl * inv_b);
    pr[4] = static_cast<float>(clipped * inv_b);
    return result;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION("macmappo::actor_loss_backward", std::vector<c10::IValue>());
    const torch::Tensor scale = grads[0].narrow(0, 0, 1);  // only the loss is differentiable
    return {ctx->saved_data["g_out"].toTensor() * scale, ctx->saved_data["g_ls"].toTensor() * scale,
            torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

ActorLossTerms ActorLoss(const std::vector<common::ActionHead>& heads, const torch::Tensor& outputs,
                         const torch::Tensor& log_std, const torch::Tensor& actions, const torch::Tensor& old_log_prob,
                         const torch::Tensor& advantages, double clip, double entropy_coef) {
  std::vector<int64_t> layout;
  int64_t d = 0, s = 0, a = 0;
  for (const common::ActionHead& h : heads) {
    const bool gauss = h.kind == common::HeadKind::kGaussian;
    layout.push_back(gauss ? 0 : 1);
    layout.push_back(h.size);
    d += h.size, s += gauss ? h.size : 0, a += gauss ? h.size : 1;
  }
  const int64_t b = outputs.dim() == 2 ? outputs.size(0) : -1;
  const bool fits = b > 0 && outputs.size(1) == d && log_std.dim() == 1 && log_std.size(0) == s &&
                    actions.dim() == 2 && actions.size(0) == b && actions.size(1) == a &&
                    old_log_prob.dim() == 1 && old_log_prob.size(0) == b && advantages.dim() == 1 &&
                    advantages.size(0) == b;
  const bool floats = outputs.scalar_type() == torch::kFloat32 && log_std.scalar_type() == torch::kFloat32 &&
                      actions.scalar_type() == torch::kFloat32 && old_log_prob.scalar_type() == torch::kFloat32 &&
                      advantages.scalar_type() == torch::kFloat32;
  if (!fits || !floats) {
    throw std::invalid_argument("ActorLoss: outputs " + c10::str(outputs.sizes()) + ", log_std " +
                                c10::str(log_std.sizes()) + ", actions " + c10::str(actions.sizes()) + ", old " +
                                c10::str(old_log_prob.sizes()) + ", advantages " + c10::str(advantages.sizes()) +
                                " (float32; the heads need outputs [B, " + std::to_string(d) + "], log_std [" +
                                std::to_string(s) + "], actions [B, " + std::to_string(a) + "], [B] terms, B > 0)");
  }
  const torch::Tensor out = ActorLossFn::apply(outputs, log_std, actions.detach(), old_log_prob.detach(),
                                               advantages.detach(), layout, clip, entropy_coef);
  const torch::Tensor stats = out.detach();
  const float* p = stats.data_ptr<float>();
  return {out[0], p[1], p[2], p[3], p[4]};
}

torch::Tensor EnsembleValueLoss(const torch::Tensor& values, const torch::Tensor& old_values,
                                const torch::Tensor& targets, const std::vector<int64_t>& rows, double clip,
                                bool clip_value, bool use_huber, double huber_delta) {
  const bool fits = values.dim() == 2 && values.scalar_type() == torch::kFloat32 &&
                    old_values.sizes() == values.sizes() && targets.sizes() == values.sizes() &&
                    old_values.scalar_type() == torch::kFloat32 && targets.scalar_type() == torch::kFloat32;
  if (!fits) throw std::invalid_argument("EnsembleValueLoss: values, old values and targets must be float [M, B] alike");
  const int64_t m_count = values.size(0), b = values.size(1);
  if (static_cast<int64_t>(rows.size()) != m_count) throw std::invalid_argument("EnsembleValueLoss: one row count per member");
  for (int64_t r : rows) {
    if (r < 0 || r > b) throw std::invalid_argument("EnsembleValueLoss: a member's rows exceed the batch");
  }
  return EnsembleValueLossFn::apply(values, old_values.detach(), targets.detach(), rows, clip, clip_value, use_huber,
                                    huber_delta);
}

}  // namespace macmappo::learner
