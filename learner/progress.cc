#include "learner/progress.h"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>

namespace macmappo::learner {

void RateWindow::Add(double t_s, int64_t env_steps) {
  points_.emplace_back(t_s, env_steps);
  while (points_.size() > 2 && points_.front().first < t_s - 120.0) points_.pop_front();
}

double RateWindow::Rate(double now_s, double window_s) const {
  for (const auto& p : points_) {
    if (p.first >= now_s - window_s) {
      const auto& last = points_.back();
      return last.first > p.first ? static_cast<double>(last.second - p.second) / (last.first - p.first) : 0.0;
    }
  }
  return 0.0;
}

std::string FormatEta(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const int64_t t = std::llround(seconds);
  const int64_t h = t / 3600, m = (t / 60) % 60, sec = t % 60;
  return h > 0 ? fmt::format("{}:{:02}:{:02}", h, m, sec) : fmt::format("{}:{:02}", m, sec);
}

std::string FormatFigure(double x) {
  if (std::isnan(x)) return "";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", x);
  return buf;
}

std::string ProgressLine(const Progress& p) {
  const UpdateStats& st = p.stats;
  return fmt::format(
      "update {} | env steps {} ({:.0f}/s 10s, {:.0f}/s 60s) | episodes {} | return {:.3f} eval {} | cost {:.3f} | "
      "macro/ep {:.1f} | lag {:.0f}/{:.2f}/{:.0f} | pi {:.4f} v {:.4f} ent {:.3f} kl {:.4f}{} | fleet {} | ETA {}",
      st.update, p.env_steps_trained, p.rate_10s, p.rate_60s, p.episodes, p.train_return, FormatFigure(p.eval_return),
      p.cost, p.macro_actions, st.policy_lag_min, st.policy_lag_mean, st.policy_lag_max, st.policy_loss, st.value_loss,
      st.entropy, st.approx_kl,
      p.constrained ? fmt::format(" | ep cost {:.3f} lambda {:.3f}", st.episode_cost, st.lagrange_multiplier)
                    : std::string(),
      p.fleet, FormatEta(p.eta_s));
}

}  // namespace macmappo::learner
