// What a running learner tells its user: the progress line logged after every update (env steps
// trained and their rate, returns, the losses, the fleet, the time left) and the figures behind
// it: rates over a sliding window of (time, env steps) and the ETA as H:MM:SS.
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <utility>

#include "learner/update_stats.h"

namespace macmappo::learner {

// A sliding window of (time [s], env steps) points, kept for 120 s.
class RateWindow {
 public:
  void Add(double t_s, int64_t env_steps);
  // Env steps per second between the oldest point within `window_s` of `now_s` and the newest;
  // 0 without two such points.
  double Rate(double now_s, double window_s) const;

 private:
  std::deque<std::pair<double, int64_t>> points_;
};

// A duration as H:MM:SS (M:SS under an hour), rounded to the second; "?" when negative or not
// finite.
std::string FormatEta(double seconds);

// A number as %.6g; "" for NaN (a figure not measured yet).
std::string FormatFigure(double x);

// The figures of one progress line.
struct Progress {
  UpdateStats stats;                 // the update's
  int64_t env_steps_trained = 0;     // by the learner (a group's: every rank's)
  double rate_10s = 0, rate_60s = 0; // env steps trained per second
  int64_t episodes = 0;              // accepted so far
  double train_return = 0;           // mean agent return of the episodes since the last update
  double eval_return = 0;            // the latest evaluation's (NaN: none yet)
  double cost = 0, macro_actions = 0;  // means over the episodes since the last update
  bool constrained = false;          // cost_limit set: the episode cost and the multiplier too
  int fleet = 0;                     // live workers
  double eta_s = 0;                  // to the env-steps budget (NaN: no budget or no rate yet)
};

// "update U | env steps N (R/s 10s, R/s 60s) | episodes E | return ... | fleet K | ETA 1:02:05".
std::string ProgressLine(const Progress& p);

}  // namespace macmappo::learner
