#include "bench/macro_bench.h"

#include <chrono>
#include <random>

#include <spdlog/spdlog.h>

#include "actor/macro/macro_env.h"
#include "bench/env_bench.h"

namespace macmappo::bench {

MacroBenchResult RunMacroBench(const MacroBenchConfig& config) {
  using Clock = std::chrono::steady_clock;
  MacroBenchResult result;

  // the plain env, as `bench env` measures it
  EnvBenchConfig ec;
  ec.scenario = config.scenario;
  ec.params = config.params;
  ec.num_envs = config.num_envs;
  ec.seconds = config.seconds;
  ec.runs = config.runs;
  ec.continuous = config.params.continuous_actions;
  const EnvBenchResult plain = RunEnvBench(ec);
  result.env_steps_per_second = plain.steps_per_second;
  result.env_runs = plain.runs_steps_per_second;

  // the wrapper with random macro-actions from a table
  std::vector<actor::macro::MacroEnv> envs;
  for (int k = 0; k < config.num_envs; ++k) {
    envs.emplace_back(config.scenario, config.params, config.macro, static_cast<uint64_t>(k), k);
  }
  const common::TaskSpec& task = envs.front().task();
  std::mt19937_64 rng(17);
  constexpr int kTable = 4096;
  std::vector<std::vector<std::vector<float>>> table(task.num_agents());
  for (int i = 0; i < task.num_agents(); ++i) {
    for (int t = 0; t < kTable; ++t) {
      std::vector<float> a = actor::macro::RandomAction(task.agents[i], rng);
      table[i].push_back(std::move(a));
    }
  }
  common::TransitionBatch batch;
  int64_t pick = 0;
  const auto advance_all = [&](int64_t& steps, int64_t& decisions, int64_t& transitions) {
    for (actor::macro::MacroEnv& e : envs) {
      for (int i : e.deciding()) {
        e.SetAction(i, table[i][pick++ % kTable]);
        ++decisions;
      }
      batch.Clear();
      steps += e.Advance(batch).primitive_steps;
      transitions += static_cast<int64_t>(batch.size());
    }
  };
  int64_t s0 = 0, d0 = 0, t0 = 0;
  for (int w = 0; w < 20; ++w) advance_all(s0, d0, t0);
  std::vector<double> dec_runs, tr_runs;
  const double per_run = config.seconds / config.runs;
  for (int r = 0; r < config.runs; ++r) {
    int64_t steps = 0, decisions = 0, transitions = 0;
    const Clock::time_point start = Clock::now();
    double elapsed = 0.0;
    while (elapsed < per_run) {
      advance_all(steps, decisions, transitions);
      elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    }
    result.macro_runs.push_back(static_cast<double>(steps) / elapsed);
    spdlog::info("bench macro: wrapper run {}/{}: {:.0f} env steps/s", r + 1, config.runs, result.macro_runs.back());
    dec_runs.push_back(static_cast<double>(decisions) / elapsed);
    tr_runs.push_back(static_cast<double>(transitions) / elapsed);
  }
  result.macro_env_steps_per_second = Median(result.macro_runs);
  result.decisions_per_second = Median(dec_runs);
  result.transitions_per_second = Median(tr_runs);
  return result;
}

}  // namespace macmappo::bench
