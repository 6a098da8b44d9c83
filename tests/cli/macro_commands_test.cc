// `macmappo rollout --dump` and `macmappo bench macro`, checked from outside like a user would.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "tests/cli/cli_test_util.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::RunCli;

TEST(RolloutCommandTest, DumpAccountingReconcilesFromOutside) {
  const fs::path file = fs::temp_directory_path() / ("rollout_" + std::to_string(::getpid()) + ".jsonl");
  const auto r = RunCli("rollout --scenario simple_tag --mode macro --episodes 3 --seed 4 gamma=0.95 --dump " +
                        file.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(file);
  std::map<std::pair<int, int>, std::vector<double>> step_rewards;  // (episode, t) -> rewards
  std::vector<json> macros;
  std::string line;
  while (std::getline(in, line)) {
    const json j = json::parse(line);
    if (j["type"] == "step") {
      step_rewards[{j["episode"].get<int>(), j["t"].get<int>()}] = j["rewards"].get<std::vector<double>>();
    } else {
      ASSERT_EQ(j["type"], "macro");
      macros.push_back(j);
    }
  }
  fs::remove(file);
  ASSERT_EQ(step_rewards.size(), 75u);
  std::map<std::pair<int, int>, int> covered;  // (episode, agent) -> steps covered
  for (const json& m : macros) {
    const int ep = m["episode"], agent = m["agent"], start = m["start_t"], tau = m["duration"];
    double ru = 0.0, r = 0.0, g = 1.0;
    for (int t = start; t < start + tau; ++t) {
      ru += step_rewards.at({ep, t})[agent];
      r += g * step_rewards.at({ep, t})[agent];
      g *= 0.95;
    }
    EXPECT_EQ(m["reward_undiscounted"].get<double>(), ru);
    EXPECT_EQ(m["reward"].get<double>(), r);
    EXPECT_EQ(m["gamma_pow"].get<double>(), g);
    EXPECT_EQ((covered[{ep, agent}]), start) << "macro-transitions tile the episode";
    covered[std::make_pair(ep, agent)] += tau;
    EXPECT_EQ(m["truncated"].get<bool>(), start + tau == 25);
  }
  EXPECT_EQ(covered.size(), 3u * 4u);
  for (const auto& [key, steps] : covered) EXPECT_EQ(steps, 25);
}

TEST(RolloutCommandTest, BadOverridesNameTheKey) {
  const auto r = RunCli("rollout --episodes 1 max_macro_steps=0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("max_macro_steps"), std::string::npos) << r.output;
  const auto u = RunCli("rollout --episodes 1 gama=0.9");
  EXPECT_EQ(u.exit_code, 2);
  EXPECT_NE(u.output.find("gama"), std::string::npos) << u.output;
  EXPECT_NE(u.output.find("gamma"), std::string::npos) << "lists what is allowed";
}

TEST(BenchMacroCommandTest, ReportsBothSidesInOneRun) {
  const auto r = RunCli("bench macro --num-envs 4 --seconds 0.05 --runs 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json j = json::parse(testing::JsonLine(r.output));
  EXPECT_GT(j.at("env_steps_per_second").get<double>(), 0.0);
  EXPECT_GT(j.at("macro_env_steps_per_second").get<double>(), 0.0);
  EXPECT_GT(j.at("decisions_per_second").get<double>(), 0.0);
}

}  // namespace
}  // namespace macmappo
