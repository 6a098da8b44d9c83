// Returns and advantages per agent over its own macro-actions, discounted by gamma^tau of each
// macro-action (not a constant gamma). No LibTorch.
#pragma once

#include <span>

namespace macmappo::learner {

// One macro-transition of one agent, with its values already de-normalized.
struct GaeStep {
  double reward = 0.0;      // R_k = sum_j gamma^j r_{t+j} over the macro-action
  double gamma_pow = 1.0;   // gamma^tau_k
  bool terminated = false;  // no bootstrap: the episode really ended
  bool truncated = false;   // time limit (or terminal flush at it)
  double value = 0.0;       // V(s_k)
  double next_value = 0.0;  // V(s_{k+1}) from the recorded next global state
};

// Generalized advantage estimation over one agent's consecutive macro-transitions `steps`
// (Schulman et al. 2016, eq. 16, with the per-step discount replaced by gamma^tau_k):
//   delta_k = R_k + gamma^tau_k (1 - term_k) V(s_{k+1}) - V(s_k)
//   A_k     = delta_k + gamma^tau_k lambda (1 - done_k) A_{k+1}
//   ret_k   = A_k + V(s_k)
// term_k is `terminated`, or `terminated || truncated` when bootstrap_on_truncation is false;
// done_k = terminated || truncated. After the last step A_{k+1} = 0. Writes `advantages` and
// `returns` (same length as `steps`).
void ComputeGae(std::span<const GaeStep> steps, double lambda, bool bootstrap_on_truncation,
                std::span<double> advantages, std::span<double> returns);

}  // namespace macmappo::learner
