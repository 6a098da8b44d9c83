// Parity with the upstream Python MPE: every episode of every golden trace, bit for bit.
#include "actor/env/golden.h"

#include <gtest/gtest.h>

#include <string>

#include "actor/env/env_spec.h"

namespace macmappo::actor::env {
namespace {

std::string GoldenPath(const std::string& scenario) {
  return std::string(MACMAPPO_TEST_DATA_DIR) + "/golden/" + scenario + ".json";
}

class GoldenReplayTest : public ::testing::TestWithParam<std::string> {};

TEST_P(GoldenReplayTest, EveryEpisodeMatchesBitForBit) {
  const GoldenFileResult r = ReplayGoldenFile(GoldenPath(GetParam()));
  for (const std::string& f : r.failures) ADD_FAILURE() << f;
  EXPECT_EQ(r.episodes_failed, 0);
  EXPECT_GE(r.episodes_passed, 8);
  EXPECT_EQ(r.discrete_episodes + r.continuous_episodes, r.episodes_passed + r.episodes_failed);
  EXPECT_EQ(r.continuous_episodes, 3);
  EXPECT_GT(r.values_compared, 1000);
  if (GetParam() != "simple_tag" && GetParam() != "simple_world_comm") {
    EXPECT_EQ(r.rewards_within_tolerance, 0) << "only exp() rewards may use the tolerance";
  }
}

INSTANTIATE_TEST_SUITE_P(AllScenarios, GoldenReplayTest, ::testing::ValuesIn(ScenarioNames()),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace macmappo::actor::env
