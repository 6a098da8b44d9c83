#include "learner/ppo_loss.h"

#include <algorithm>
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

torch::Tensor EnsembleValueLoss(const torch::Tensor& values, const torch::Tensor& old_values,
                                const torch::Tensor& targets, const std::vector<int64_t>& rows, double clip,
                                bool clip_value, bool use_huber, double huber_delta) {
  const int64_t m_count = values.size(0), b = values.size(1);
  if (static_cast<int64_t>(rows.size()) != m_count) throw std::invalid_argument("EnsembleValueLoss: one row count per member");
  torch::Tensor weight = torch::zeros({m_count, b});
  float* w = weight.data_ptr<float>();
  for (int64_t m = 0; m < m_count; ++m) {
    if (rows[m] < 0 || rows[m] > b) throw std::invalid_argument("EnsembleValueLoss: a member's rows exceed the batch");
    std::fill(w + m * b, w + m * b + rows[m], rows[m] > 0 ? 1.0f / static_cast<float>(rows[m]) : 0.0f);
  }
  return (ValueLossElements(values, old_values, targets, clip, clip_value, use_huber, huber_delta) * weight).sum(1);
}

}  // namespace macmappo::learner
