#include "learner/gae.h"

namespace macmappo::learner {

void ComputeGae(std::span<const GaeStep> steps, double lambda, bool bootstrap_on_truncation,
                std::span<double> advantages, std::span<double> returns) {
  double next_adv = 0.0;
  for (size_t i = steps.size(); i-- > 0;) {
    const GaeStep& s = steps[i];
    const bool done = s.terminated || s.truncated;
    const bool no_bootstrap = s.terminated || (!bootstrap_on_truncation && s.truncated);
    const double delta = s.reward + s.gamma_pow * (no_bootstrap ? 0.0 : 1.0) * s.next_value - s.value;
    const double adv = delta + s.gamma_pow * lambda * (done ? 0.0 : 1.0) * next_adv;
    advantages[i] = adv;
    returns[i] = adv + s.value;
    next_adv = adv;
  }
}

}  // namespace macmappo::learner
