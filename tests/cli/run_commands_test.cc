// `macmappo train` configuration handling, the shipped configs and the deployment files.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "tests/cli/cli_test_util.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;
using testing::RunCli;

const fs::path kRoot = fs::path(MACMAPPO_TEST_DATA_DIR).parent_path().parent_path();

TEST(TrainCommandTest, EveryShippedConfigValidates) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(kRoot / "configs")) {
    if (e.path().extension() != ".conf") continue;
    ++n;
    const auto r = RunCli("train --dry-run --config " + e.path().string());
    EXPECT_EQ(r.exit_code, 0) << e.path() << "\n" << r.output;
    const std::string name = e.path().stem().string();
    const std::string mode = name.substr(name.rfind('_') + 1);
    EXPECT_NE(r.output.find("mode=" + mode), std::string::npos) << e.path();
  }
  EXPECT_EQ(n, 18) << "one macro and one primitive config per scenario";
}

TEST(TrainCommandTest, DefaultsTrainMacroMappoOnSimpleSpread) {
  const auto r = RunCli("train --dry-run");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("scenario=simple_spread\n"), std::string::npos);
  EXPECT_NE(r.output.find("N=3\n"), std::string::npos);
  EXPECT_NE(r.output.find("mode=macro\n"), std::string::npos) << r.output;
}

TEST(TrainCommandTest, BadKeysAndValuesNameTheKey) {
  auto r = RunCli("train --dry-run lerning_rate=3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("lerning_rate"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("learner settings"), std::string::npos) << "lists what is allowed";
  r = RunCli("train --dry-run lr=-1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("lr"), std::string::npos);
  r = RunCli("train --dry-run scenario=simple_spred");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("simple_spread"), std::string::npos);
  r = RunCli("train --dry-run --config /nonexistent.conf");
  EXPECT_EQ(r.exit_code, 2);
  r = RunCli("train --dry-run num_envs=0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("num_envs"), std::string::npos);
}

TEST(DeployTest, ComposeFileValidates) {
  if (std::system("command -v docker-compose > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "docker-compose not installed; compose validation skipped";
  }
  const std::string cmd = "docker-compose -f " + (kRoot / "deploy/docker-compose.yml").string() + " config -q";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

}  // namespace
}  // namespace macmappo
