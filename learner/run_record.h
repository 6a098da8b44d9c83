// The run's record, one row per update, written from one column table: RUN_DIR/metrics.csv (a
// column per field, in table order, appended on resume; readers go by the header's names) and the
// TensorBoard scalars of the fields that have a tag (RUN_DIR/events.out.tfevents.*, x = env
// steps). A field is added in one place: the table in run_record.cc.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "learner/event_writer.h"
#include "learner/update_stats.h"

namespace macmappo::learner {

// What one update's row holds besides the update's own statistics.
struct UpdateRow {
  UpdateStats stats;
  int64_t env_steps = 0;      // the learner's counters after the update
  int64_t episodes = 0;
  int64_t transitions = 0;
  int64_t dropped_stale = 0;
  // means over the training episodes that ended since the last row (NaN: none)
  double train_return = 0, team_return = 0, cost = 0, collisions = 0, macro_actions = 0, episode_length = 0,
         macro_duration = 0;
  double eval_return = 0, eval_team_return = 0;  // the latest evaluation (NaN: none yet)
  int64_t eval_env_steps = -1;  // env steps its weights were trained on; -1: none yet
  bool eval_fresh = false;      // it arrived since the last row (TensorBoard logs it once, at eval_env_steps)
  double env_steps_per_second = 0;  // over the last 10 s
  double update_s = 0;              // the update's wall time
  double wall_s = 0;                // since the learner started
  bool constrained = false;         // cost_limit set: the constraint's scalars are logged
};

class RunRecord {
 public:
  // Opens RUN_DIR/metrics.csv (a new one with its header unless `resume` finds one to append to)
  // and a new event file. Throws std::runtime_error when either cannot be written.
  RunRecord(const std::string& run_dir, bool resume);
  // Appends `row` to both and flushes them.
  void Write(const UpdateRow& row);

 private:
  std::ofstream csv_;
  EventWriter events_;
};

// metrics.csv's column names, in order.
std::vector<std::string> MetricsColumns();

}  // namespace macmappo::learner
