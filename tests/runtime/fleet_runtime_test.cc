// A fleet that comes and goes under a standalone learner started on its default flags (no count
// of workers declared): the way people scale a run, starting a learner and pointing workers at it
// as machines become free, losing some and bringing them back.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "common/checkpoint_files.h"
#include "tests/common/net_test_util.h"
#include "tests/runtime/runtime_test_util.h"

namespace macmappo {
namespace {

using std::chrono::seconds;

// The share of the transitions the workers created that the learner dropped as stale.
double StaleShare(const json& acc) {
  const json& t = acc.at("total");
  return static_cast<double>(t.at("dropped_stale").get<int64_t>()) /
         static_cast<double>(std::max<int64_t>(1, t.at("created").get<int64_t>()));
}

// One worker, then a second, against a learner with no --expected-workers: the learner paces
// whoever is there, so (unlike a fixed per-worker share) nothing piles up and goes stale, and the
// env-steps budget is reached by what was trained, not by what arrived.
TEST(FleetRuntimeTest, AStandaloneLearnerPacesTheWorkersThatAreThere) {
  const fs::path run = TempDir("fleet_paced_run");
  PipedChild learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " env_steps=400000 batch_size=1000 num_envs=4 ppo_epochs=1 eval_every_episodes=0");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  Child w0(kCli + " worker --connect " + addr + " > /dev/null 2>&1");
  ASSERT_TRUE(learner.ReadUntil("update 3 |")) << learner.log();
  Child w1(kCli + " worker --connect " + addr + " > /dev/null 2>&1");
  ASSERT_TRUE(learner.ReadUntil("joined (fleet: 2 workers)")) << learner.log();
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  EXPECT_EQ(w0.Wait(seconds(30)), 0);
  EXPECT_EQ(w1.Wait(seconds(30)), 0);
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  ExpectNothingLost(acc);
  EXPECT_LE(StaleShare(acc), 0.01) << acc.dump(1);
  // the budget counts trained env steps: the batches add up to it
  int64_t trained = 0;
  for (const std::string& b : MetricsColumn(run, "batch_env_steps")) trained += std::stoll(b);
  EXPECT_GE(trained, 400000);
  EXPECT_EQ(acc.at("env_steps_trained").get<int64_t>(), trained) << acc.dump(1);
  EXPECT_NE(learner.log().find("env steps trained"), std::string::npos) << learner.log();
  fs::remove_all(run);
}

// Joins, leaves and crashes mid-run: workers started one after another, a host launcher adding 8
// processes, workers killed with SIGKILL (one of the launcher's comes back, restarted by it), and
// the learner killed with SIGKILL and started again with --auto-resume while the workers keep
// running and register again by themselves. The stale share is measured over the whole run,
// changes included (so it bounds the share outside the seconds around each change).
TEST(FleetRuntimeTest, WorkersJoinLeaveAndDieAndTheLearnerRestartsUnderThem) {
  const fs::path run = TempDir("fleet_churn_run");
  const std::string keys = " --run-dir " + run.string() +
                           " --auto-resume env_steps=3000000 batch_size=1000 num_envs=4 ppo_epochs=1 "
                           "eval_every_episodes=0 checkpoint_every=10 worker_timeout_s=4";
  // ports the restarted learner binds again (below the ephemeral range: nothing takes them meanwhile)
  common::HeldPortRun ports(3);
  ASSERT_GT(ports.first(), 0) << "no three consecutive free ports";
  ports.Release();
  PipedChild first(kCli + " learner --bind tcp://127.0.0.1:" + std::to_string(ports.first()) + keys);
  const std::string addr = first.BoundAddress();
  ASSERT_FALSE(addr.empty()) << first.log();
  const std::string worker = kCli + " worker --connect " + addr + " --learner-timeout 3";
  Child w0(worker + " > /dev/null 2>&1");
  ASSERT_TRUE(first.ReadUntil("update 2 |")) << first.log();
  Child w1(worker + " > /dev/null 2>&1");
  ASSERT_TRUE(first.ReadUntil("joined (fleet: 2 workers)")) << first.log();
  PipedChild launcher(worker + " --processes 8");
  ASSERT_TRUE(first.ReadUntil("joined (fleet: 10 workers)")) << first.log() << launcher.log();
  // crashes: a lone worker, and the oldest of the launcher's processes (the launcher restarts it)
  w1.Kill(SIGKILL);
  ASSERT_TRUE(Sh("pkill -KILL -o -P " + std::to_string(launcher.pid()) + " macmappo")) << launcher.log();
  ASSERT_TRUE(first.ReadUntil("declared gone")) << first.log();
  ASSERT_TRUE(first.ReadUntil(" | ETA")) << "training goes on without them: " << first.log();
  // the learner crashes and comes back on the same address; the workers find it by themselves
  first.Kill(SIGKILL);
  PipedChild second(kCli + " learner --bind " + addr + keys);
  EXPECT_EQ(second.Finish(seconds(300)), 0) << second.log();
  EXPECT_NE(second.log().find("learner: resumed from"), std::string::npos) << second.log();
  EXPECT_NE(second.log().find("stopping (env-steps budget)"), std::string::npos) << second.log();
  EXPECT_NE(second.log().find("joined (fleet: 9 workers)"), std::string::npos) << "the survivors registered again: "
                                                                             << second.log();
  EXPECT_EQ(w0.Wait(seconds(30)), 0);
  EXPECT_EQ(launcher.Finish(seconds(60)), 0) << launcher.log();
  EXPECT_NE(launcher.log().find("restarting"), std::string::npos) << launcher.log();
  // the resumed run's counters went on from the checkpoint to the budget
  const size_t at = second.log().find("env steps, version");
  ASSERT_NE(at, std::string::npos) << second.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  ExpectNothingLost(acc);
  EXPECT_LE(StaleShare(acc), 0.01) << acc.dump(1);
  const std::vector<std::string> steps = MetricsColumn(run, "env_steps");
  ASSERT_FALSE(steps.empty());
  EXPECT_GE(std::stoll(steps.back()), 3000000);
  // over both learners' lives (the counters are checkpointed): stale at most 1% of what arrived
  const int64_t used = std::stoll(MetricsColumn(run, "transitions").back());
  const int64_t stale = std::stoll(MetricsColumn(run, "dropped_stale").back());
  EXPECT_LE(static_cast<double>(stale), 0.01 * static_cast<double>(used + stale)) << used << " used, " << stale << " stale";
  fs::remove_all(run);
}

// A worker that first registers with a resumed learner takes an id that no returning worker
// holds, so three workers keep three accounts: the checkpoint carries the next free id, and
// where it does not (a checkpoint without it, or a group's rank beyond 0, which resumes from rank
// 0's state) a returning worker that finds its id given away is given a fresh one. The two
// workers of the first learner are stopped across the restart, so the new worker is first.
TEST(FleetRuntimeTest, AWorkerThatFirstJoinsAResumedLearnerTakesNoReturningWorkersId) {
  for (const bool checkpoint_has_ids : {true, false}) {
    SCOPED_TRACE(checkpoint_has_ids ? "the checkpoint has the next id" : "the checkpoint has no ids");
    const fs::path run = TempDir("fleet_ids_run");
    const std::string args = " --run-dir " + run.string() +
                             " updates=100000 checkpoint_every=1 batch_size=1000 num_envs=4 ppo_epochs=1 "
                             "eval_every_episodes=0 env_steps=0";
    common::HeldPortRun ports(3);  // bound again by the restarted learner (net_test_util.h: why these)
    ASSERT_GT(ports.first(), 0) << "no three consecutive free ports";
    ports.Release();
    PipedChild first(kCli + " learner --bind tcp://127.0.0.1:" + std::to_string(ports.first()) + args);
    const std::string addr = first.BoundAddress();
    ASSERT_FALSE(addr.empty()) << first.log();
    PipedChild w0(kCli + " worker --connect " + addr + " --learner-timeout 60");
    PipedChild w1(kCli + " worker --connect " + addr + " --learner-timeout 60");
    ASSERT_TRUE(first.ReadUntil("update 3 |")) << first.log();
    ASSERT_TRUE(first.ReadUntil("| fleet 2 |")) << first.log();
    w0.Signal(SIGSTOP);
    w1.Signal(SIGSTOP);
    first.Kill(SIGKILL);
    if (!checkpoint_has_ids) {
      const std::string ckpt = common::ResolveCheckpoint(run.string());
      json state = json::parse(std::ifstream(fs::path(ckpt) / "state.json"));
      ASSERT_TRUE(state.contains("fleet")) << state.dump();
      state.erase("fleet");
      std::ofstream(fs::path(ckpt) / "state.json") << state.dump(1);
      common::WriteCheckpointManifest(ckpt, {"model.pt", "state.json", "actor.weights"});
    }
    PipedChild second(kCli + " learner --bind " + addr + args + " --resume");
    ASSERT_TRUE(second.ReadUntil("resumed from")) << second.log();
    PipedChild w2(kCli + " worker --connect " + addr);
    ASSERT_TRUE(second.ReadUntil(checkpoint_has_ids ? "worker 2 joined" : "worker 0 joined")) << second.log();
    w0.Signal(SIGCONT);
    w1.Signal(SIGCONT);
    ASSERT_TRUE(second.ReadUntil("joined (fleet: 3 workers)")) << second.log();
    for (int u = 0; u < 5; ++u) ASSERT_TRUE(second.ReadUntil("| fleet 3 |")) << second.log();
    second.Signal(SIGINT);
    EXPECT_EQ(second.Finish(), 0) << second.log();
    EXPECT_EQ(w0.Finish(), 0) << w0.log();
    EXPECT_EQ(w1.Finish(), 0) << w1.log();
    EXPECT_EQ(w2.Finish(), 0) << w2.log();
    if (!checkpoint_has_ids) {
      // the first of them back found its id held by the new worker (which one is up to the kernel)
      const std::string returning = w0.log() + w1.log();
      EXPECT_NE(returning.find("for another worker; this worker is worker"), std::string::npos) << returning;
    }
    const json acc = json::parse(std::ifstream(run / "accounting.json"));
    std::vector<std::string> ids;
    for (const auto& [id, w] : acc.at("workers").items()) {
      if (id != "-1" && w.at("received").get<int64_t>() > 0) ids.push_back(id);
    }
    EXPECT_EQ(ids, (std::vector<std::string>{"0", "1", "2"})) << "three workers, three accounts: " << acc.dump();
    fs::remove_all(run);
  }
}

// Hosts that come and go: three network namespaces as worker hosts, each with a host launcher of
// two processes, against a learner in a namespace of its own. On a bounded schedule, a host's link
// goes down and comes back, and a host's launcher and its processes are SIGKILLed and started
// again, until the wall-clock budget ends the run (MACMAPPO_FLEET_SOAK_S seconds, default 40;
// scripts/soak.sh --hosts runs it for minutes). Nothing hangs, the run reaches its budget, and the
// accounting reconciles. Root only (network namespaces); skipped otherwise.
TEST(FleetMultiHostTest, HostsAddedAndTakenAwayOnASchedule) {
  constexpr int kHosts = 3;
  NetLab lab(kHosts);
  if (!lab.why().empty()) GTEST_SKIP() << lab.why() << "; multi-host fleet test skipped";
  const char* soak = std::getenv("MACMAPPO_FLEET_SOAK_S");
  const int budget_s = soak != nullptr ? std::max(30, std::atoi(soak)) : 40;
  const fs::path run = TempDir("fleet_hosts_run");
  PipedChild learner("ip netns exec " + lab.learner() + " " + kCli + " learner --bind tcp://0.0.0.0:0 --insecure --run-dir " +
                     run.string() + " env_steps=0 wall_clock_s=" + std::to_string(budget_s) +
                     " batch_size=1000 num_envs=4 ppo_epochs=1 eval_every_episodes=0 worker_timeout_s=3");
  const std::string bound = learner.BoundAddress();
  ASSERT_FALSE(bound.empty()) << learner.log();
  const std::string port = std::to_string(common::PortOf(bound));
  const auto host_command = [&](int k) {
    return "ip netns exec " + lab.worker(k) + " " + kCli + " worker --connect tcp://" + lab.learner_ip(k) + ":" + port +
           " --processes 2 --learner-timeout 3 --connect-deadline 60";
  };
  std::vector<std::unique_ptr<PipedChild>> hosts;
  for (int k = 0; k < kHosts; ++k) {
    hosts.push_back(std::make_unique<PipedChild>(host_command(k)));
    ASSERT_TRUE(learner.ReadUntil("(fleet: " + std::to_string(2 * k + 2) + " workers)")) << learner.log();
  }
  // the schedule: alternately a host's link down and up, and a host's processes killed and
  // started again, each step waiting (bounded) for the learner to see it, while time is left
  const auto start = std::chrono::steady_clock::now();
  const auto left = [&] { return budget_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  int partitions = 0, crashes = 0;
  for (int step = 0; left() > 15.0; ++step) {
    const int k = step % kHosts;
    if (step % 2 == 0) {
      ASSERT_TRUE(lab.SetLink(k, false));
      ASSERT_TRUE(learner.ReadUntil("declared gone", seconds(30))) << learner.log();
      ASSERT_TRUE(lab.SetLink(k, true));
      ++partitions;
    } else {
      hosts[static_cast<size_t>(k)]->Kill(SIGKILL);
      ASSERT_TRUE(learner.ReadUntil("declared gone", seconds(30))) << learner.log();
      hosts[static_cast<size_t>(k)] = std::make_unique<PipedChild>(host_command(k));
      ++crashes;
    }
    ASSERT_TRUE(learner.ReadUntil("(fleet: " + std::to_string(2 * kHosts) + " workers)", seconds(60)))
        << "every host back: " << learner.log();
  }
  EXPECT_GE(partitions + crashes, 2) << "the schedule ran";
  EXPECT_EQ(learner.Finish(seconds(budget_s + 60)), 0) << learner.log();
  EXPECT_NE(learner.log().find("stopping (wall-clock budget)"), std::string::npos) << learner.log();
  for (auto& h : hosts) EXPECT_EQ(h->Finish(seconds(60)), 0) << h->log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  ExpectNothingLost(acc);
  std::printf("fleet soak: %d s, %d partitions, %d host crashes, %lld transitions created, %lld used, %lld stale\n",
              budget_s, partitions, crashes, static_cast<long long>(acc.at("total").at("created").get<int64_t>()),
              static_cast<long long>(acc.at("total").at("used").get<int64_t>()),
              static_cast<long long>(acc.at("total").at("dropped_stale").get<int64_t>()));
  fs::remove_all(run);
}

}  // namespace
}  // namespace macmappo
