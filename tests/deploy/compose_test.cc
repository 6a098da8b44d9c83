// The compose files as documented: each mode resolves (docker-compose config) to the commands and
// environment its header promises, and since no docker engine runs here, the resolved command
// lines themselves run as processes on loopback (container paths mapped to temporary folders)
// and train, including the learner's restart after a crash. Also: the runtime image's package
// list covers every library the binaries load.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/common/child_process.h"
#include "tests/common/net_test_util.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using testing::ChildProcess;

const fs::path kRoot = fs::path(MACMAPPO_TEST_DATA_DIR).parent_path().parent_path();
const std::string kCli = MACMAPPO_CLI_PATH;

// stdout of `cmd` (sh), and its exit code.
std::pair<int, std::string> Shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(("timeout 120 " + cmd).c_str(), "r");
  if (p == nullptr) return {-1, out};
  char buf[4096];
  size_t n = 0;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

bool HaveCompose() {
  return std::system("command -v docker-compose > /dev/null 2>&1 && python3 -c 'import yaml' 2> /dev/null") == 0;
}

// `docker-compose [env-file] -f FILE config` with `env` in front, as JSON (python3's yaml).
json ComposeConfig(const std::string& env, const std::string& file, const std::string& env_file = "") {
  const auto [code, out] =
      Shell("env " + env + " docker-compose " + (env_file.empty() ? "" : "--env-file " + env_file + " ") + "-f " +
          (kRoot / file).string() +
          " config | python3 -c 'import json, sys, yaml; print(json.dumps(yaml.safe_load(sys.stdin)))'");
  EXPECT_EQ(code, 0) << out;
  return code == 0 ? json::parse(out) : json::object();
}

std::vector<std::string> Command(const json& service) { return service.at("command").get<std::vector<std::string>>(); }

std::string After(const std::vector<std::string>& args, const std::string& flag) {
  for (size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] == flag) return args[i + 1];
  }
  return "";
}

// A container's paths on this machine: /runs, /src and /keys into `tmp`, the repository and the
// keys folder; the service name `learner` to loopback.
std::string MapPaths(std::string s, const fs::path& tmp, const fs::path& keys) {
  const auto swap = [&](const std::string& from, const std::string& to) {
    if (s.rfind(from, 0) == 0) s = to + s.substr(from.size());
  };
  swap("/runs/", (tmp / "runs").string() + "/");
  swap("/src/", kRoot.string() + "/");
  swap("/keys", keys.string());
  swap("tcp://learner:", "tcp://127.0.0.1:");
  return s;
}

// The service's resolved command and environment as one shell command line on this machine.
std::string CommandLine(const json& service, const fs::path& tmp, const fs::path& keys, const std::string& extra = "") {
  std::string line = "env";
  for (const auto& [k, v] : service.at("environment").items()) line += " " + k + "='" + MapPaths(v.get<std::string>(), tmp, keys) + "'";
  line += " " + kCli;
  for (const std::string& a : Command(service)) line += " '" + MapPaths(a, tmp, keys) + "'";
  return line + " " + extra;
}

TEST(DeployTest, EveryComposeModeResolvesAsDocumentedAndItsCommandsTrainOnLoopback) {
  if (!HaveCompose()) GTEST_SKIP() << "docker-compose or python3-yaml not installed; compose modes not checked";
  const fs::path tmp = fs::temp_directory_path() / ("macmappo_compose_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  const fs::path keys = tmp / "keys";
  fs::create_directories(keys / "workers");
  ASSERT_EQ(Shell(kCli + " keygen --out " + (keys / "learner").string()).first, 0);
  ASSERT_EQ(Shell(kCli + " keygen --out " + (keys / "workers/compose").string()).first, 0);
  for (const std::string mode : {"keys", "insecure"}) {
    SCOPED_TRACE(mode);
    common::HeldPortRun ports(3);  // the learner's P, P+1 and P+2
    ASSERT_GT(ports.first(), 0) << "no three consecutive free ports";
    const int port = ports.first();
    const std::string env = "MACMAPPO_PORT=" + std::to_string(port) + " MACMAPPO_PORT_LAST=" + std::to_string(port + 2) +
                            " MACMAPPO_KEYS=" + keys.string() + " MACMAPPO_RUN=" + mode + " MACMAPPO_WORKERS=2";
    const json c = ComposeConfig(env, "deploy/docker-compose.yml",
                                 mode == "insecure" ? (kRoot / "deploy/insecure.env").string() : "");
    ASSERT_TRUE(c.contains("services")) << c.dump();
    const json& learner = c["services"]["learner"];
    const json& worker = c["services"]["worker"];
    // what the header promises: restarts resume, the worker count sets both sides, healthchecks
    const std::vector<std::string> largs = Command(learner), wargs = Command(worker);
    EXPECT_NE(std::find(largs.begin(), largs.end(), "--auto-resume"), largs.end());
    EXPECT_EQ(After(largs, "--expected-workers"), "2");
    EXPECT_EQ(After(wargs, "--processes"), "2");
    EXPECT_EQ(learner.value("restart", ""), "on-failure");
    EXPECT_EQ(worker.value("restart", ""), "on-failure");
    EXPECT_TRUE(learner.contains("healthcheck") && worker.contains("healthcheck"));
    const json& le = learner["environment"];
    const json& we = worker["environment"];
    if (mode == "keys") {
      EXPECT_EQ(le["MACMAPPO_CURVE_SECRET"], "/keys/learner.key");
      EXPECT_EQ(le["MACMAPPO_CURVE_ALLOW"], "/keys/workers");
      EXPECT_EQ(we["MACMAPPO_CURVE_SECRET"], "/keys/workers/compose.key");
      EXPECT_EQ(we["MACMAPPO_CURVE_SERVER"], "/keys/learner.pub");
    } else {
      for (const char* k : {"MACMAPPO_CURVE_SECRET", "MACMAPPO_CURVE_ALLOW"}) EXPECT_EQ(le[k], "") << k;
      for (const char* k : {"MACMAPPO_CURVE_SECRET", "MACMAPPO_CURVE_SERVER"}) EXPECT_EQ(we[k], "") << k;
      EXPECT_EQ(le["MACMAPPO_INSECURE"], "1");
    }
    EXPECT_EQ(we["MACMAPPO_LEARNER"], "tcp://learner:" + std::to_string(port));

    // the resolved command lines, run here: learner (a small budget on top) and the worker launcher
    const std::string budget = "env_steps=12000 eval_every_episodes=0 checkpoint_every=2";
    ports.Release();
    auto lp = std::make_unique<ChildProcess>(CommandLine(learner, tmp, keys, budget));
    ChildProcess wp(CommandLine(worker, tmp, keys));
    if (mode == "keys") {
      // a crash mid-run: the service restarts with the same command and resumes the run
      ASSERT_TRUE(lp->ReadUntil("update 3 |")) << lp->log() << wp.log();
      lp->Kill(SIGKILL);
      lp = std::make_unique<ChildProcess>(CommandLine(learner, tmp, keys, budget));
      ASSERT_TRUE(lp->ReadUntil("--auto-resume: resuming")) << lp->log();
    }
    EXPECT_EQ(lp->Finish(std::chrono::seconds(240)), 0) << lp->log();
    EXPECT_EQ(wp.Finish(std::chrono::seconds(60)), 0) << wp.log();
    const fs::path run = tmp / "runs" / mode;
    std::ifstream a(run / "accounting.json");
    ASSERT_TRUE(a.good()) << lp->log();
    const json acc = json::parse(a);
    EXPECT_GE(acc.at("env_steps").get<int64_t>(), 12000);
    EXPECT_EQ(acc.at("total").at("sent"), acc.at("total").at("received")) << acc.dump();
    if (mode == "insecure") {
      EXPECT_NE(lp->log().find("--insecure"), std::string::npos) << "the learner warns";
    }
  }
  fs::remove_all(tmp);
}

TEST(DeployTest, TheWorkersOnlyComposeFileNeedsAndUsesLearnerHost) {
  if (!HaveCompose()) GTEST_SKIP() << "docker-compose or python3-yaml not installed; compose modes not checked";
  const json c = ComposeConfig("LEARNER_HOST=10.1.2.3 MACMAPPO_PORT=6000 MACMAPPO_WORKERS=8", "deploy/docker-compose.workers.yml");
  ASSERT_TRUE(c.contains("services")) << c.dump();
  const json& w = c["services"]["worker"];
  EXPECT_EQ(w["environment"]["MACMAPPO_LEARNER"], "tcp://10.1.2.3:6000");
  EXPECT_EQ(After(Command(w), "--processes"), "8");
  EXPECT_EQ(w["environment"]["MACMAPPO_CURVE_SECRET"], "/keys/workers/compose.key");
  const auto [code, out] = Shell("env -u LEARNER_HOST docker-compose -f " + (kRoot / "deploy/docker-compose.workers.yml").string() +
                               " config 2>&1");
  EXPECT_NE(code, 0);
  EXPECT_NE(out.find("set LEARNER_HOST"), std::string::npos) << out;
}

TEST(DeployTest, KeysNeverEnterTheImageAndTheRuntimeStageHasEveryLibrary) {
  std::ifstream di(kRoot / ".dockerignore");
  std::string ignore((std::istreambuf_iterator<char>(di)), std::istreambuf_iterator<char>());
  EXPECT_NE(ignore.find("\ndeploy/keys/\n"), std::string::npos) << ignore;
  EXPECT_NE(ignore.find("\n**/*.key\n"), std::string::npos) << ignore;
  if (std::system("command -v apt-cache > /dev/null 2>&1 && command -v dpkg > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "no apt-cache / dpkg: the runtime package list is not checked";
  }
  const auto [code, out] = Shell("bash " + (kRoot / "scripts/check_runtime_deps.sh").string() + " " +
                               fs::path(kCli).parent_path().string() + " 2>&1");
  EXPECT_EQ(code, 0) << out;
}

}  // namespace
}  // namespace macmappo
