#include "learner/ppo_loss.h"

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

}  // namespace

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
