// Replays golden reference traces (shared/mpe_reference/golden format, see tests/data/golden/
// README.md) through Env and compares every number. Used by the parity test and by
// `macmappo mpe-check`.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace macmappo::actor::env {

// Outcome of replaying one golden file.
struct GoldenFileResult {
  std::string path;
  std::string scenario;
  int episodes_passed = 0;
  int episodes_failed = 0;
  int discrete_episodes = 0;
  int continuous_episodes = 0;
  int64_t values_compared = 0;        // numbers compared (positions, velocities, comm, obs, ...)
  int64_t rewards_within_tolerance = 0;  // exp-path rewards equal only within kExpRewardTol
  std::vector<std::string> failures;  // first mismatches, "episode E step T: what" (capped)
};

// Thrown by ReplayGoldenFile for a JSON file that is not a trace (no "episodes", e.g. index.json).
class NotATraceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Tolerance for simple_tag / simple_world_comm rewards, whose bound() goes through exp and can
// differ from numpy's vectorised exp by 1 ulp (SPEC §9.4).
inline constexpr double kExpRewardTol = 1e-12;

// Replays every episode of the golden JSON file at `path`: builds the scenario with the file's
// params, loads each recorded initial state, applies the recorded actions and compares decoded
// forces, positions, velocities, comm and observations bit for bit and rewards exactly (or within
// kExpRewardTol for simple_tag / simple_world_comm). A file that cannot be read or parsed, or
// whose spec does not match, throws std::runtime_error naming the file and the problem.
GoldenFileResult ReplayGoldenFile(const std::string& path);

}  // namespace macmappo::actor::env
