// What the runtime tests share: the CLI, temporary run directories, the checks of a finished
// run's record and accounting, and the network-namespace lab of the multi-host tests.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/common/child_process.h"
#include "tests/common/event_reader.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kCli = MACMAPPO_CLI_PATH;
// a small, fast run: 4 updates of 1,000 env steps on simple_spread, an evaluation round every 60 episodes
const int kSmallRunEvalEvery = 60;
const std::string kSmallRun = "updates=4 batch_size=1000 num_envs=4 ppo_epochs=2 eval_every_episodes=" +
                              std::to_string(kSmallRunEvalEvery) + " eval_episodes=2 env_steps=0";

inline fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

// Children whose output is read (PipedChild) or only waited for (Child): the same bounded
// process helper (tests/common/child_process.h).
using PipedChild = testing::ChildProcess;
using Child = testing::ChildProcess;

// Runs `cmd` through the shell; true on exit status 0.
inline bool Sh(const std::string& cmd) { return std::system(cmd.c_str()) == 0; }

// Every transition the workers created ends as exactly one of: used, stale, invalid, incomplete,
// dropped by a full buffer, or unused at the stop.
inline void ExpectNothingLost(const json& acc) {
  const json& t = acc.at("total");
  const auto n = [&](const char* k) { return t.at(k).get<int64_t>(); };
  EXPECT_GT(n("created"), 0);
  EXPECT_EQ(n("created"), n("used") + n("dropped_stale") + n("dropped_invalid") + n("dropped_incomplete") +
                              n("dropped_buffer") + n("unused_at_stop") + n("pending_unused"))
      << acc.dump(1);
}

// The cells of one metrics.csv column, one per update (empty when the column is missing).
inline std::vector<std::string> MetricsColumn(const fs::path& run, const std::string& column) {
  std::ifstream m(run / "metrics.csv");
  std::string header, line;
  std::getline(m, header);
  std::vector<std::string> names;
  for (std::stringstream h(header); std::getline(h, line, ',');) names.push_back(line);
  const size_t col = static_cast<size_t>(std::find(names.begin(), names.end(), column) - names.begin());
  std::vector<std::string> cells;
  if (col == names.size()) return cells;
  while (std::getline(m, line)) {
    std::stringstream r(line);
    std::string cell;
    for (size_t i = 0; i <= col; ++i) std::getline(r, cell, ',');
    cells.push_back(cell);
  }
  return cells;
}

// Checks the run directory of a finished run with `n_workers` clean workers.
inline void ExpectCompleteRun(const fs::path& run, int n_workers, int updates) {
  // metrics: one row per update
  std::ifstream m(run / "metrics.csv");
  std::string header;
  std::getline(m, header);
  for (const char* col : {"update", "env_steps", "episodes", "train_return", "eval_return", "cost",
                          "macro_actions_per_episode", "env_steps_per_second", "policy_lag_mean",
                          "macro_duration_mean"}) {
    EXPECT_NE(header.find(col), std::string::npos) << col;
  }
  // the realized mean macro-action duration: between one step and the 25-step episode, and with
  // N=3 agents never below length x agents / the most macro-actions of an update's episodes
  const std::vector<std::string> durations = MetricsColumn(run, "macro_duration_mean"),
                                 macros = MetricsColumn(run, "macro_actions_per_episode");
  ASSERT_EQ(durations.size(), macros.size());
  for (size_t i = 0; i < durations.size(); ++i) {
    const double d = std::stod(durations[i]);
    EXPECT_GE(d, 1.0) << "row " << i;
    EXPECT_LE(d, 25.0) << "row " << i;
    // Jensen: the mean of 75 / m over episodes is at least 75 / (the mean of m)
    EXPECT_GE(d, 75.0 / std::stod(macros[i]) - 1e-6) << "row " << i;
  }
  const std::vector<std::string> evals = MetricsColumn(run, "eval_return");
  EXPECT_EQ(static_cast<int>(evals.size()), updates);
  EXPECT_TRUE(std::any_of(evals.begin(), evals.end(), [](const std::string& e) { return !e.empty(); }))
      << "an evaluation round was reported";
  // each reported evaluation names the env steps its weights were trained on: those of an earlier
  // update after which the episode count reached the next multiple of eval_every_episodes
  const std::vector<std::string> steps = MetricsColumn(run, "env_steps"), episodes = MetricsColumn(run, "episodes"),
                                 eval_steps = MetricsColumn(run, "eval_env_steps");
  ASSERT_EQ(eval_steps.size(), evals.size());
  std::vector<std::string> rounds;  // env_steps of the updates that started a round
  int64_t next_round_at = kSmallRunEvalEvery;
  for (size_t i = 0; i < evals.size(); ++i) {
    EXPECT_EQ(evals[i].empty(), eval_steps[i].empty()) << "row " << i;
    if (!eval_steps[i].empty()) {
      EXPECT_NE(std::find(rounds.begin(), rounds.end(), eval_steps[i]), rounds.end())
          << "row " << i << ": eval_env_steps " << eval_steps[i] << " is not an earlier round's";
    }
    if (std::stoll(episodes[i]) >= next_round_at) {
      rounds.push_back(steps[i]);
      next_round_at += kSmallRunEvalEvery;
    }
  }
  // a checkpoint
  bool ckpt = false;
  for (const auto& e : fs::directory_iterator(run / "checkpoints")) {
    ckpt = ckpt || fs::exists(e.path() / "manifest.json");
  }
  EXPECT_TRUE(ckpt);
  // TensorBoard events beside the metrics; the evaluation scalars sit at the env steps their
  // weights were trained on, one per result metrics.csv reports
  bool events = false;
  std::vector<std::string> eval_event_steps;
  for (const auto& e : fs::directory_iterator(run)) {
    if (e.path().filename().string().rfind("events.out.tfevents.", 0) != 0) continue;
    events = events || fs::file_size(e.path()) > 500;
    for (const auto& ev : testing_events::ReadEventFile(e.path().string())) {
      if (ev.tag == "eval/return") eval_event_steps.push_back(std::to_string(ev.step));
    }
  }
  EXPECT_TRUE(events);
  std::vector<std::string> reported;  // eval_env_steps each time the reported result changes
  for (size_t i = 0; i < eval_steps.size(); ++i) {
    if (!evals[i].empty() && (i == 0 || evals[i] != evals[i - 1] || eval_steps[i] != eval_steps[i - 1])) {
      reported.push_back(eval_steps[i]);
    }
  }
  EXPECT_FALSE(eval_event_steps.empty());
  for (const std::string& s : eval_event_steps) {
    EXPECT_NE(std::find(reported.begin(), reported.end(), s), reported.end()) << "eval/return at step " << s;
  }
  EXPECT_LE(eval_event_steps.size(), evals.size() - static_cast<size_t>(std::count(evals.begin(), evals.end(), "")));
  // accounting reconciles exactly
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  const json& t = acc.at("total");
  EXPECT_EQ(acc.at("version").get<int>(), updates);
  EXPECT_EQ(t.at("sent"), t.at("received"));
  EXPECT_EQ(t.at("received").get<int64_t>(),
            t.at("accepted").get<int64_t>() + t.at("dropped_stale").get<int64_t>() +
                t.at("dropped_invalid").get<int64_t>() + t.at("unused_at_stop").get<int64_t>());
  EXPECT_EQ(t.at("accepted").get<int64_t>(), t.at("used").get<int64_t>() + t.at("pending_unused").get<int64_t>());
  ExpectNothingLost(acc);
  EXPECT_GT(t.at("used").get<int64_t>(), 0);
  EXPECT_EQ(t.at("dropped_invalid"), 0);
  int workers = 0;
  for (const auto& [id, w] : acc.at("workers").items()) {
    if (id == "-1") continue;
    ++workers;
    EXPECT_TRUE(w.at("clean_exit").get<bool>()) << "worker " << id;
    EXPECT_EQ(w.at("sent"), w.at("received")) << "worker " << id;
    // applied every version from the one it joined at
    EXPECT_EQ(w.at("versions_received").get<int>(), updates + 1 - w.at("first_version").get<int>())
        << "worker " << id;
    EXPECT_EQ(w.at("last_version").get<int>(), updates) << "worker " << id;
  }
  EXPECT_EQ(workers, n_workers);
}

// Network namespaces: one "host" for the learner and one per worker, each worker joined to the
// learner by its own veth link (10.213.<k+1>.1 learner side, .2 worker side).
class NetLab {
 public:
  explicit NetLab(int workers) : tag_(std::to_string(::getpid())), workers_(workers) {  // pids are unique
    if (::geteuid() != 0 || !Sh("command -v ip > /dev/null 2>&1") || !Sh("ip netns list > /dev/null 2>&1")) {
      why_ = "needs root and iproute2 (ip netns)";
      return;
    }
    Cleanup();
    bool ok = Sh("ip netns add " + learner());
    for (int k = 0; k < workers && ok; ++k) {
      const std::string a = "vl" + std::to_string(k) + tag_, b = link(k);
      const std::string net = "10.213." + std::to_string(k + 1);
      ok = Sh("ip netns add " + worker(k)) && Sh("ip link add " + a + " type veth peer name " + b) &&
           Sh("ip link set " + a + " netns " + learner()) && Sh("ip link set " + b + " netns " + worker(k)) &&
           Sh("ip -n " + learner() + " addr add " + net + ".1/24 dev " + a) &&
           Sh("ip -n " + worker(k) + " addr add " + net + ".2/24 dev " + b) &&
           Sh("ip -n " + learner() + " link set " + a + " up") && Sh("ip -n " + worker(k) + " link set " + b + " up") &&
           Sh("ip -n " + worker(k) + " link set lo up");
    }
    ok = ok && Sh("ip -n " + learner() + " link set lo up");
    if (!ok) {
      Cleanup();
      why_ = "could not create network namespaces here (no CAP_NET_ADMIN?)";
    }
  }
  ~NetLab() { Cleanup(); }
  const std::string& why() const { return why_; }  // "" when the lab is up
  std::string learner() const { return "mml" + tag_; }
  std::string worker(int k) const { return "mmw" + std::to_string(k) + tag_; }
  std::string link(int k) const { return "vw" + std::to_string(k) + tag_; }  // worker k's end
  // the learner's address as worker k reaches it
  std::string learner_ip(int k) const { return "10.213." + std::to_string(k + 1) + ".1"; }
  // Takes worker k's link down or up (a partition).
  bool SetLink(int k, bool up) { return Sh("ip -n " + worker(k) + " link set " + link(k) + (up ? " up" : " down")); }

 private:
  void Cleanup() {
    Sh("ip netns del " + learner() + " 2>/dev/null");
    for (int k = 0; k < workers_; ++k) Sh("ip netns del " + worker(k) + " 2>/dev/null");
  }
  std::string tag_;
  int workers_;
  std::string why_;
};

}  // namespace
}  // namespace macmappo
