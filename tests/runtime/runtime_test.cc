// The actor-learner runtime end to end: learner plus 2 worker processes over loopback TCP (via
// `macmappo train`, and as separate `learner` / `worker` processes), and the same with the
// learner and each worker in its own network namespace joined by veth links.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "actor/macro/env_settings.h"
#include "actor/env/env_spec.h"
#include "actor/macro/macro_env.h"
#include "common/codec.h"
#include "common/policy_overrides.h"
#include "common/transport.h"
#include "proto/macmappo.pb.h"
#include "tests/cli_test_util.h"
#include "tests/common/child_process.h"
#include "tests/common/event_reader.h"
#include "tests/common/net_test_util.h"
#include "tests/runtime/runtime_test_util.h"

namespace macmappo {
namespace {

namespace v1 = ::macmappo::v1;
namespace fs = std::filesystem;
using nlohmann::json;

TEST(RuntimeTest, TrainRunsLearnerAndTwoWorkerProcessesOverLoopbackTcp) {
  const fs::path run = TempDir("train_run");
  const auto r = testing::RunCli("train --workers 2 --run-dir " + run.string() + " " + kSmallRun);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("tcp://127.0.0.1:"), std::string::npos) << "loopback TCP";
  ExpectCompleteRun(run, 2, 4);
  EXPECT_TRUE(fs::exists(run / "config.txt"));
  // the run directory evaluates through its newest checkpoint
  const auto e = testing::RunCli("eval --checkpoint " + run.string() + " --episodes 3 --json");
  ASSERT_EQ(e.exit_code, 0) << e.output;
  // stdout holds the JSON line; logs (stderr, merged here) are separate lines
  const size_t at = e.output.find("{\"");
  ASSERT_NE(at, std::string::npos) << e.output;
  const json ev = json::parse(e.output.substr(at, e.output.find('\n', at) - at));
  EXPECT_EQ(ev.at("episodes"), 3);
  EXPECT_EQ(ev.at("policy_version"), 4);
  EXPECT_EQ(ev.at("length_mean").get<double>(), 25.0);
  for (const char* k : {"return_mean", "team_return_mean", "cost_mean", "collisions_mean", "macro_actions_mean",
                        "return_std"}) {
    EXPECT_TRUE(ev.contains(k)) << k;
  }
  // one team (every agent cooperates): its return is the mean over all agents
  ASSERT_EQ(ev.at("team_returns").size(), 1u) << ev.dump();
  EXPECT_NEAR(ev.at("team_returns").at("good").at("mean").get<double>(), ev.at("return_mean").get<double>(), 1e-9);
  fs::remove_all(run);
}

TEST(RuntimeTest, BadMessagesNeverReachABatchAndAreCounted) {
  const fs::path run = TempDir("bad_run");
  Child learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() + " --expected-workers 1 " +
                kSmallRun);
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  common::WorkerTransport attacker(addr, common::TransportConfig{});
  // a request that does not parse is answered with a refusal, not a crash
  const auto reply = attacker.Request("\xff\x01garbage", std::chrono::milliseconds(10000));
  ASSERT_TRUE(reply.has_value());
  common::ReplyDecoded decoded;
  ASSERT_EQ(common::DecodeReply(*reply, decoded), "");
  ASSERT_TRUE(decoded.config);
  EXPECT_FALSE(decoded.config->accepted);
  EXPECT_NE(decoded.config->reason.find("bad request"), std::string::npos);
  // a worker of another build is refused, and the reason names both builds
  const std::string other = "macmappo-0.0.9 commit 0123456789ab wire 000000000000";
  const auto refused = attacker.Request(common::EncodeConfigRequest({other, -1}), std::chrono::milliseconds(10000));
  ASSERT_TRUE(refused.has_value());
  common::ReplyDecoded refusal;
  ASSERT_EQ(common::DecodeReply(*refused, refusal), "");
  ASSERT_TRUE(refusal.config);
  EXPECT_FALSE(refusal.config->accepted);
  EXPECT_NE(refusal.config->reason.find(other), std::string::npos) << refusal.config->reason;
  EXPECT_NE(refusal.config->reason.find(common::BuildVersion()), std::string::npos) << refusal.config->reason;
  // garbage, a wrong schema version and a rollout from a worker that never said hello
  common::RolloutMessage fake;
  fake.worker_id = 77;
  fake.episodes.resize(1);
  fake.episodes[0].stats.length = 25;
  fake.episodes[0].stats.returns.assign(3, 0.0);
  fake.episodes[0].stats.env_returns.assign(3, 0.0);
  fake.episodes[0].stats.costs.assign(3, 0.0);
  fake.episodes[0].stats.macro_actions.assign(3, 0);
  v1::WorkerMessage wrong_version;
  wrong_version.set_schema_version(42);
  wrong_version.mutable_heartbeat()->set_worker_id(0);
  for (const std::string& bad : {std::string("not a protobuf \xff\xff\xff"), wrong_version.SerializeAsString(),
                                 common::EncodeRollout(fake)}) {
    ASSERT_TRUE(attacker.Send(bad));
  }
  // a real worker then finishes the run
  Child w0(kCli + " worker --connect " + addr + " > /dev/null 2>&1");
  EXPECT_EQ(learner.Wait(std::chrono::seconds(120)), 0) << learner.log();
  EXPECT_EQ(w0.Wait(std::chrono::seconds(30)), 0) << w0.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_EQ(acc.at("workers").at("-1").at("invalid_messages").get<int>(), 3);
  EXPECT_EQ(acc.at("version").get<int>(), 4) << "training went on";
  EXPECT_EQ(acc.at("workers").at("0").at("sent"), acc.at("workers").at("0").at("received"));
  ExpectNothingLost(acc);
  fs::remove_all(run);
}

TEST(RuntimeTest, SeparateLearnerAndWorkerProcessesTrainTogether) {
  const fs::path run = TempDir("apart_run");
  // the learner alone, on its default flags; the workers join when they are up
  Child learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                " updates=100000 batch_size=1000 num_envs=4 ppo_epochs=2 eval_every_episodes=60 eval_episodes=2 "
                "env_steps=0");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  Child w0(kCli + " worker --connect " + addr + " > /dev/null 2>&1");
  Child w1(kCli + " worker --connect " + addr + " > /dev/null 2>&1");
  ASSERT_TRUE(learner.ReadUntil("joined (fleet: 2 workers)")) << learner.log();
  ASSERT_TRUE(learner.ReadUntil(" eval -")) << "an evaluation round came back: " << learner.log();
  learner.Signal(SIGINT);
  EXPECT_EQ(learner.Wait(std::chrono::seconds(120)), 0) << learner.log();
  EXPECT_EQ(w0.Wait(std::chrono::seconds(30)), 0) << w0.log();
  EXPECT_EQ(w1.Wait(std::chrono::seconds(30)), 0) << w1.log();
  std::ifstream a(run / "accounting.json");
  ExpectCompleteRun(run, 2, json::parse(a).at("updates").get<int>());
  fs::remove_all(run);
}

TEST(RuntimeTest, CtrlCWritesAFinalCheckpointAndStopsEveryProcessCleanly) {
  const fs::path run = TempDir("sigint_run");
  // like a terminal's Ctrl-C: SIGINT to the whole process group (train and its workers)
  PipedChild train(kCli + " train --workers 2 --run-dir " + run.string() +
                   " updates=1000 batch_size=1000 num_envs=4 ppo_epochs=2 eval_every_episodes=0 env_steps=0"
                   " checkpoint_every=1000");
  ASSERT_TRUE(train.ReadUntil("update 3 |")) << train.log();
  train.Signal(SIGINT);
  EXPECT_EQ(train.Finish(), 0) << train.log();
  EXPECT_NE(train.log().find("stopping (interrupted)"), std::string::npos) << train.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  const int updates = acc.at("updates").get<int>();
  EXPECT_GE(updates, 3);
  EXPECT_LT(updates, 1000);
  char name[32];
  std::snprintf(name, sizeof(name), "ckpt_%08d", updates);
  EXPECT_TRUE(fs::exists(run / "checkpoints" / name / "manifest.json")) << "final checkpoint at the stop";
  for (const auto& [id, w] : acc.at("workers").items()) {
    if (id != "-1") {
      EXPECT_TRUE(w.at("clean_exit").get<bool>()) << "worker " << id;
    }
  }
  ExpectNothingLost(acc);
  fs::remove_all(run);
}

TEST(RuntimeTest, LearnerKilledAndResumedWorkersReconnectByThemselves) {
  const fs::path run = TempDir("resume_run");
  const std::string learner_args = " --run-dir " + run.string() +
                                   " --expected-workers 2 updates=200 checkpoint_every=2 batch_size=1000 num_envs=4 "
                                   "ppo_epochs=2 eval_every_episodes=0 env_steps=0";
  // both workers registered with the first learner (it paces whichever are there:
  // --expected-workers is only a hint) before it is killed past update 5
  // the restarted learner binds the first one's address again: ports below the kernel's ephemeral
  // range, which no connection's own port or port-0 bind takes in between
  common::HeldPortRun ports(3);
  ASSERT_GT(ports.first(), 0) << "no three consecutive free ports";
  ports.Release();
  PipedChild first(kCli + " learner --bind tcp://127.0.0.1:" + std::to_string(ports.first()) + learner_args);
  const std::string addr = first.BoundAddress();
  ASSERT_FALSE(addr.empty()) << first.log();
  const std::string learner_cmd = kCli + " learner --bind " + addr + learner_args;
  Child w0(kCli + " worker --connect " + addr + " --learner-timeout 3 > /dev/null 2>&1");
  Child w1(kCli + " worker --connect " + addr + " --learner-timeout 3 > /dev/null 2>&1");
  ASSERT_TRUE(first.ReadUntil("update 5 |")) << first.log();
  ASSERT_TRUE(first.ReadUntil("| fleet 2 |")) << first.log();
  first.Kill(SIGKILL);
  // a restart from the newest complete checkpoint; the running workers find it by themselves
  PipedChild second(learner_cmd + " --resume");
  EXPECT_EQ(second.Finish(), 0) << second.log();
  EXPECT_NE(second.log().find("resumed from"), std::string::npos) << second.log();
  // the newest complete checkpoint at the kill was update 4 or a later one
  const size_t at = second.log().find("(update ");
  ASSERT_NE(at, std::string::npos) << second.log();
  const int resumed_at = std::atoi(second.log().c_str() + at + 8);
  EXPECT_GE(resumed_at, 4) << "restored counters: " << second.log();
  EXPECT_EQ(resumed_at % 2, 0) << "checkpoints every 2 updates";
  EXPECT_EQ(w0.Wait(std::chrono::seconds(30)), 0);
  EXPECT_EQ(w1.Wait(std::chrono::seconds(30)), 0);
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_EQ(acc.at("updates").get<int>(), 200) << "training went on to its budget";
  EXPECT_EQ(acc.at("version").get<int>(), 200);
  int joined = 0;
  for (const auto& [id, w] : acc.at("workers").items()) joined += id != "-1" && w.at("received").get<int64_t>() > 0;
  EXPECT_EQ(joined, 2) << "both workers contributed to the resumed learner\n" << second.log();
  fs::remove_all(run);
}

TEST(RuntimeTest, ASilentWorkerIsDeclaredGoneAfterTheTimeoutAndWelcomedBack) {
  const fs::path run = TempDir("silent_run");
  PipedChild learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " --expected-workers 1 updates=100000 batch_size=1000 num_envs=4 ppo_epochs=1 "
                     "eval_every_episodes=0 env_steps=0 worker_timeout_s=1.5");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  PipedChild worker(kCli + " worker --connect " + addr + " --learner-timeout 60");
  ASSERT_TRUE(learner.ReadUntil("update 1 |")) << learner.log();
  worker.Signal(SIGSTOP);  // alive but silent: no heartbeats, no data
  ASSERT_TRUE(learner.ReadUntil("worker 0 silent for 2 s, declared gone")) << learner.log();
  worker.Signal(SIGCONT);
  // once it speaks again it counts again: training goes on with it
  ASSERT_TRUE(learner.ReadUntil("update ")) << learner.log();
  learner.Signal(SIGINT);
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  EXPECT_EQ(worker.Finish(), 0) << worker.log();
  // the worker that was declared gone and came back is still fully accounted for
  std::ifstream a(run / "accounting.json");
  ExpectNothingLost(json::parse(a));
  fs::remove_all(run);
}

// Envs that start together end together: 16 envs x 100 steps hand in 1,600 env steps at once, a
// whole batch; and with every macro-action 4 steps long (reaching never ends one) a growing
// batch (1,600 to 9,600) is not a whole number of waves of 8 envs x 100 steps. The learner grants
// whole waves while what the fleet owes it falls short of the batch being filled, so every
// version gets about a batch: nothing ages past max_policy_lag, and little is left at the stop.
TEST(RuntimeTest, WavesOfEpisodesThatDoNotFitABatchArePacedByGrants) {
  struct Case {
    std::string keys;
    double max_lag;  // mean over updates of the batch's mean policy lag
  };
  for (const Case& c : {Case{"num_envs=16 batch_size=1600 batch_size_end=0", 1.5},
                        Case{"num_envs=8 batch_size=1600 batch_size_end=9600 max_macro_steps=4 reach_tolerance=1e-9 "
                             "controller=pd_continuous",
                             0.5}}) {
    const fs::path run = TempDir("wave_run");
    PipedChild train(kCli + " train --workers 2 --run-dir " + run.string() + " " + c.keys +
                     " max_cycles=100 ppo_epochs=1 eval_every_episodes=0 env_steps=100000");
    ASSERT_EQ(train.Finish(), 0) << train.log();
    std::ifstream in(run / "accounting.json");
    const json a = json::parse(in);
    ExpectNothingLost(a);
    EXPECT_EQ(a.at("total").at("dropped_stale").get<int64_t>(), 0) << c.keys << ": " << a.dump();
    if (c.keys.find("batch_size_end=0") != std::string::npos) {
      EXPECT_LE(a.at("total").at("unused_at_stop").get<int64_t>(), 2 * 1600 * 3 / 4)
          << "at most two batches' transitions (3 agents per 4 env steps at most) left at the stop: " << a.dump();
    }
    const std::vector<std::string> lags = MetricsColumn(run, "policy_lag_mean");
    ASSERT_GE(lags.size(), 10u);
    double sum = 0;
    for (const std::string& l : lags) sum += std::stod(l);
    EXPECT_LE(sum / static_cast<double>(lags.size()), c.max_lag) << c.keys;
    fs::remove_all(run);
  }
}

// A growing batch (batch_size_end): the learner waits for more env steps each update and grants
// the workers what the batch of the moment needs.
TEST(RuntimeTest, AGrowingBatchPacesTheWorkersByTheBatchOfTheMoment) {
  const fs::path run = TempDir("growing_run");
  PipedChild learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " --expected-workers 1 batch_size=400 batch_size_end=2000 env_steps=12000 num_envs=4 "
                     "ppo_epochs=1 eval_every_episodes=0 pace=true");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  PipedChild worker(kCli + " worker --connect " + addr);
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  EXPECT_EQ(worker.Finish(), 0) << worker.log();
  // the batches grew: the first update took ~400 env steps, the last well over 1,000
  const std::vector<std::string> batches = MetricsColumn(run, "batch_env_steps");
  ASSERT_GE(batches.size(), 2u);
  EXPECT_LT(std::stol(batches.front()), 600);
  EXPECT_GT(std::stol(batches.back()), 1000);
  // the last batch took the rest of the budget: every env step taken in was trained on, the
  // budget was reached, and nothing was left pending at the stop
  int64_t trained = 0;
  for (const std::string& b : batches) trained += std::stoll(b);
  EXPECT_EQ(trained, std::stoll(MetricsColumn(run, "env_steps").back()));
  EXPECT_GE(trained, 12000);
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_EQ(acc.at("total").at("pending_unused").get<int64_t>(), 0) << acc.dump(1);
  ExpectNothingLost(acc);
  fs::remove_all(run);
}

TEST(RuntimeTest, AWorkerBehindTheLearnersWeightsGetsThemAgain) {
  // a learner at version 2 (resumed), and a worker that registers and then keeps reporting
  // version 0, as one that missed the broadcasts (a partition, a slow subscriber) would; it sends
  // no data, so no update can publish new weights: the learner must send the current ones again
  const fs::path run = TempDir("behind_run");
  const std::string small = " batch_size=1000 num_envs=4 ppo_epochs=1 eval_every_episodes=0 env_steps=0";
  const auto first = testing::RunCli("train --workers 1 --run-dir " + run.string() + " updates=2 checkpoint_every=1" + small);
  ASSERT_EQ(first.exit_code, 0) << first.output;
  PipedChild learner(kCli + " learner --resume --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " --expected-workers 1 updates=100000" + small);
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  common::WorkerTransport t(addr, common::TransportConfig{});
  common::ReplyDecoded cr, hr;
  const auto c = t.Request(common::EncodeConfigRequest({}), std::chrono::milliseconds(20000));
  ASSERT_TRUE(c.has_value());
  ASSERT_EQ(common::DecodeReply(*c, cr), "");
  ASSERT_TRUE(cr.config && cr.config->accepted);
  common::KeyValues kv = cr.config->run_config;
  const std::string scenario = kv.at("scenario");
  kv.erase("scenario");
  common::PolicyConfig policy;
  common::ApplyPolicyOverrides(kv, policy);
  const actor::macro::EnvAndMacroConfig env_cfg = actor::macro::ParseEnvAndMacro(scenario, kv);
  common::HelloMessage hello;
  hello.worker_id = cr.config->worker_id;
  hello.scenario = scenario;
  hello.params = actor::env::ScenarioParamsToKeyValues(scenario, env_cfg.params);
  hello.spec = actor::macro::MacroEnv(scenario, env_cfg.params, env_cfg.macro, 0).task();
  const auto h = t.Request(common::EncodeHello(hello), std::chrono::milliseconds(20000));
  ASSERT_TRUE(h.has_value());
  ASSERT_EQ(common::DecodeReply(*h, hr), "");
  ASSERT_TRUE(hr.hello && hr.hello->accepted) << (hr.hello ? hr.hello->reason : "");
  const int64_t version = hr.hello->weights.version;
  ASSERT_EQ(version, 2) << "resumed at update 2";
  EXPECT_EQ(hello.worker_id, 1) << "the first run's worker was worker 0: a new worker of the resumed run is not";
  // report version 0 (about 5 times a second) until weights come, for at most 30 s
  std::optional<common::WeightsMessage> again;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!again && std::chrono::steady_clock::now() < deadline) {
    ASSERT_TRUE(t.Send(common::EncodeHeartbeat({hello.worker_id, 0, 0, 0, 0, 0})));
    const auto b = t.PollBroadcast(std::chrono::milliseconds(200));
    common::BroadcastDecoded msg;
    if (b && common::DecodeBroadcast(*b, msg).empty() && msg.weights) again = msg.weights;
  }
  ASSERT_TRUE(again.has_value()) << "no weights within 30 s";
  EXPECT_EQ(again->version, version) << "the current weights, not an update's";
  EXPECT_EQ(again->actor_blob, hr.hello->weights.actor_blob);
  learner.Signal(SIGINT);
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  EXPECT_NE(learner.log().find("worker " + std::to_string(hello.worker_id) +
                               " still acts with weights version 0 (current 2); sending them again"),
            std::string::npos)
      << learner.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_GE(acc.at("transport").at("weights_resent").get<int>(), 1);
  EXPECT_EQ(acc.at("version").get<int>(), 2) << "no update happened: the broadcast was a resend";
  fs::remove_all(run);
}

TEST(RuntimeTest, AWorkerWhoseLearnerIsGoneRetriesThenExitsWithAClearMessage) {
  // nobody at the address from the start: back off, retry, give up at the deadline
  const common::HeldPort held;  // bound by this test, listening nowhere: connections are refused
  const std::string nobody = held.address();
  const auto r = testing::RunCli("worker --connect " + nobody + " --connect-deadline 1.5");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("no learner answered at " + nobody + " within 2 s"), std::string::npos) << r.output;

  // the learner dies mid-run: the worker notices its silence, tries to register again, exits
  const fs::path run = TempDir("gone_run");
  PipedChild learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " --expected-workers 1 updates=100000 batch_size=1000 num_envs=4 ppo_epochs=1 "
                     "eval_every_episodes=0 env_steps=0");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  PipedChild worker(kCli + " worker --connect " + addr + " --learner-timeout 1 --connect-deadline 2");
  ASSERT_TRUE(learner.ReadUntil("update 1 |")) << learner.log();
  learner.Kill(SIGKILL);
  ASSERT_TRUE(worker.ReadUntil("no word from the learner; registering again")) << worker.log();
  EXPECT_EQ(worker.Finish(), 1) << worker.log();
  EXPECT_NE(worker.log().find("is gone (no answer within 2 s); exiting"), std::string::npos) << worker.log();
  fs::remove_all(run);
}

TEST(RuntimeTest, TrainRestartsAWorkerKilledMidRunAndFinishes) {
  const fs::path run = TempDir("kill_run");
  // train runs with its output on a pipe; the test reacts to its progress lines. Unpaced
  // (pace=false), so the killed worker is always mid-episode: a paced one may be waiting for a
  // grant with nothing running, and then nothing of it is incomplete.
  PipedChild train(kCli + " train --workers 2 --run-dir " + run.string() +
                   " updates=30 batch_size=1000 num_envs=4 ppo_epochs=2 eval_every_episodes=0 env_steps=0 pace=false");
  ASSERT_TRUE(train.ReadUntil("update 2 |")) << train.log();
  // SIGKILL the oldest worker process of this train
  ASSERT_TRUE(Sh("pkill -KILL -o -P " + std::to_string(train.pid()) + " macmappo")) << train.log();
  EXPECT_EQ(train.Finish(std::chrono::seconds(180)), 0) << train.log();
  const std::string log = train.log();
  EXPECT_NE(log.find("restarting"), std::string::npos) << log;
  EXPECT_NE(log.find("1 worker restarts"), std::string::npos) << log;
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_EQ(acc.at("version").get<int>(), 30) << "training went on to its budget";
  // the restarted worker joined again and contributed
  size_t joins = 0;
  for (size_t at = log.find(" joined ("); at != std::string::npos; at = log.find(" joined (", at + 1)) ++joins;
  EXPECT_EQ(joins, 3u) << log;
  const json& t = acc.at("total");
  EXPECT_EQ(t.at("received").get<int64_t>(),
            t.at("accepted").get<int64_t>() + t.at("dropped_stale").get<int64_t>() +
                t.at("dropped_invalid").get<int64_t>() + t.at("unused_at_stop").get<int64_t>());
  // the killed worker's transitions in flight, in its buffer or in running episodes are
  // incomplete; with them every created transition is accounted for
  EXPECT_GE(t.at("dropped_incomplete").get<int64_t>(), t.at("sent").get<int64_t>() - t.at("received").get<int64_t>());
  EXPECT_GT(t.at("dropped_incomplete").get<int64_t>(), 0);
  ExpectNothingLost(acc);
  fs::remove_all(run);
}


// The host launcher: one command starts this host's share of workers, restarts one that is
// killed (and counts it), and on SIGTERM stops them all cleanly before it exits.
TEST(RuntimeTest, AHostLauncherRunsItsWorkersRestartsOneKilledAndStopsThemOnSigterm) {
  const fs::path run = TempDir("launcher_run");
  PipedChild learner(kCli + " learner --bind tcp://127.0.0.1:0 --run-dir " + run.string() +
                     " --expected-workers 2 updates=100000 batch_size=1000 num_envs=4 ppo_epochs=1 "
                     "eval_every_episodes=0 env_steps=0");
  const std::string addr = learner.BoundAddress();
  ASSERT_FALSE(addr.empty()) << learner.log();
  PipedChild launcher(kCli + " worker --connect " + addr + " --processes 2");
  ASSERT_TRUE(launcher.ReadUntil("worker launcher: 2 worker processes -> " + addr)) << launcher.log();
  ASSERT_TRUE(learner.ReadUntil("update 2 |")) << learner.log();
  // SIGKILL the oldest worker process of the launcher: it is restarted and joins again
  ASSERT_TRUE(Sh("pkill -KILL -o -P " + std::to_string(launcher.pid()) + " macmappo")) << launcher.log();
  ASSERT_TRUE(launcher.ReadUntil("restarting")) << launcher.log();
  ASSERT_TRUE(learner.ReadUntil(" joined (")) << learner.log();
  ASSERT_TRUE(learner.ReadUntil("update ")) << learner.log();
  // SIGTERM to the launcher alone: it stops both workers, which say goodbye, and exits 0
  launcher.SignalLeader(SIGTERM);
  EXPECT_EQ(launcher.Finish(), 0) << launcher.log();
  EXPECT_NE(launcher.log().find("worker launcher: done; 1 worker restarts"), std::string::npos) << launcher.log();
  learner.Signal(SIGINT);
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  int clean = 0;
  for (const auto& [id, w] : acc.at("workers").items()) clean += id != "-1" && w.at("clean_exit").get<bool>();
  EXPECT_EQ(clean, 2) << "the two running at the stop said goodbye: " << acc.dump(1);
  ExpectNothingLost(acc);
  fs::remove_all(run);
}

// A bad launcher invocation is refused before any worker starts.
TEST(RuntimeTest, AHostLauncherRefusesAWorkerIdAndABadAddress) {
  const auto with_id = testing::RunCli("worker --connect tcp://127.0.0.1:5555 --processes 2 --worker-id 3");
  EXPECT_EQ(with_id.exit_code, 2) << with_id.output;
  EXPECT_NE(with_id.output.find("with --processes the learner assigns each its id"), std::string::npos) << with_id.output;
  const auto bad = testing::RunCli("worker --connect udp://x:1 --processes 2");
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("unknown scheme"), std::string::npos) << bad.output;
}

TEST(RuntimeMultiHostTest, APartitionedWorkerDropsBoundedCountedAndResumes) {
  NetLab lab(1);
  if (!lab.why().empty()) GTEST_SKIP() << lab.why() << "; partition test skipped";
  const fs::path run = TempDir("partition_run");
  // the learner's namespace has a port space of its own; the kernel picks the port there
  PipedChild learner("ip netns exec " + lab.learner() + " " + kCli + " learner --insecure --bind tcp://0.0.0.0:0" +
                     " --run-dir " + run.string() +
                     " --expected-workers 1 updates=12 batch_size=1000 num_envs=4 ppo_epochs=2 "
                     "eval_every_episodes=0 env_steps=0 worker_timeout_s=300 pace=false");
  const std::string bound = learner.BoundAddress();
  ASSERT_FALSE(bound.empty()) << learner.log();
  const int port = common::PortOf(bound);
  // a small buffer and ZeroMQ queue, so the partition fills them quickly
  PipedChild worker("ip netns exec " + lab.worker(0) + " " + kCli + " worker --connect tcp://" + lab.learner_ip(0) +
                    ":" + std::to_string(port) +
                    " --flush-transitions 100 --max-pending-transitions 400 --send-hwm 1 --learner-timeout 300 "
                    "--connect-deadline 300");
  ASSERT_TRUE(learner.ReadUntil("update 2 |")) << learner.log();
  EXPECT_EQ(worker.log().find("outgoing buffer full"), std::string::npos) << "no drops while the link is up";
  ASSERT_TRUE(lab.SetLink(0, false));
  // the worker goes on stepping; its buffer overflows and it says so
  ASSERT_TRUE(worker.ReadUntil("outgoing buffer full")) << worker.log();
  ASSERT_TRUE(lab.SetLink(0, true));
  ASSERT_TRUE(worker.ReadUntil("sending again")) << worker.log();
  EXPECT_EQ(learner.Finish(), 0) << learner.log();
  EXPECT_EQ(worker.Finish(), 0) << worker.log();
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  EXPECT_EQ(acc.at("version").get<int>(), 12) << "training went on after the partition";
  const json& w = acc.at("workers").at("0");
  EXPECT_GT(w.at("dropped_buffer").get<int64_t>(), 0);
  // memory stayed bounded while it dropped: the LibTorch-free worker runs in ~12 MB, its 400
  // pending transitions and one queued batch add well under 1 MB
  const size_t at = worker.log().find("peak RSS ");
  ASSERT_NE(at, std::string::npos) << worker.log();
  const double peak_mb = std::stod(worker.log().substr(at + 9));
  EXPECT_LT(peak_mb, 64.0) << "MB";
  RecordProperty("worker_peak_rss_mb", std::to_string(peak_mb));
  EXPECT_TRUE(w.at("clean_exit").get<bool>());
  EXPECT_EQ(w.at("sent"), w.at("received"));
  ExpectNothingLost(acc);
  fs::remove_all(run);
}

TEST(RuntimeMultiHostTest, LearnerAndWorkersInSeparateNetworkNamespaces) {
  NetLab lab(2);
  if (!lab.why().empty()) GTEST_SKIP() << lab.why() << "; multi-host test skipped";
  const std::string l = lab.learner(), w0 = lab.worker(0), w1 = lab.worker(1);
  const fs::path run = TempDir("netns_run");
  const fs::path keys = TempDir("netns_keys");
  for (const char* k : {"learner", "allowed/w0", "allowed/w1", "stranger"}) {
    ASSERT_TRUE(Sh(kCli + " keygen --out " + (keys / k).string() + " > /dev/null"));
  }
  const std::string k = keys.string();
  // binding 0.0.0.0 without keys (or --insecure) is refused outright
  const auto unkeyed = testing::RunCli("learner --bind tcp://0.0.0.0:0 --run-dir " + run.string() + " " + kSmallRun);
  EXPECT_EQ(unkeyed.exit_code, 2) << unkeyed.output;
  EXPECT_NE(unkeyed.output.find("can be reached from other machines"), std::string::npos) << unkeyed.output;
  {
    // the learner's namespace has a port space of its own; the kernel picks the port there
    Child learner("ip netns exec " + l + " " + kCli + " learner --bind tcp://0.0.0.0:0" + " --curve-secret " + k +
                  "/learner.key --curve-allow " + k + "/allowed --run-dir " + run.string() +
                  " updates=100000 batch_size=1000 num_envs=4 ppo_epochs=2 eval_every_episodes=60 eval_episodes=2 "
                  "env_steps=0");
    const std::string bound = learner.BoundAddress();
    ASSERT_FALSE(bound.empty()) << learner.log();
    const int port = common::PortOf(bound);
    const std::string at0 = " --connect tcp://10.213.1.1:" + std::to_string(port);
    const std::string at1 = " --connect tcp://10.213.2.1:" + std::to_string(port);
    // a worker with an unlisted key and one without CURVE are turned away and say why
    const auto stranger = testing::RunCli("worker" + at0 + " --connect-deadline 20 --curve-secret " + k +
                                          "/stranger.key --curve-server " + k + "/learner.pub", "ip netns exec " + w0);
    EXPECT_NE(stranger.exit_code, 0);
    EXPECT_NE(stranger.output.find("refused this worker's CURVE key"), std::string::npos) << stranger.output;
    const auto plain = testing::RunCli("worker" + at1 + " --connect-deadline 20", "ip netns exec " + w1);
    EXPECT_NE(plain.exit_code, 0);
    EXPECT_NE(plain.output.find("requires CURVE"), std::string::npos) << plain.output;
    Child c0("ip netns exec " + w0 + " " + kCli + " worker" + at0 + " --curve-secret " + k +
             "/allowed/w0.key --curve-server " + k + "/learner.pub > /dev/null 2>&1");
    Child c1("ip netns exec " + w1 + " " + kCli + " worker" + at1 + " --curve-secret " + k +
             "/allowed/w1.key --curve-server " + k + "/learner.pub > /dev/null 2>&1");
    // both train a while, then Ctrl-C stops the run
    ASSERT_TRUE(learner.ReadUntil("joined (fleet: 2 workers)")) << learner.log();
    ASSERT_TRUE(learner.ReadUntil(" eval -")) << "an evaluation round came back: " << learner.log();
    learner.Signal(SIGINT);
    EXPECT_EQ(learner.Wait(std::chrono::seconds(120)), 0) << learner.log();
    EXPECT_EQ(c0.Wait(std::chrono::seconds(30)), 0) << c0.log();
    EXPECT_EQ(c1.Wait(std::chrono::seconds(30)), 0) << c1.log();
  }
  // only the two listed workers got in: theirs are the only messages (none invalid) and
  // accounted ids; the learner counted the refused handshakes
  std::ifstream a(run / "accounting.json");
  const json acc = json::parse(a);
  ExpectCompleteRun(run, 2, acc.at("updates").get<int>());
  EXPECT_EQ(acc.at("workers").size(), 2u);
  EXPECT_EQ(acc.at("total").at("invalid_messages"), 0);
  EXPECT_GE(acc.at("transport").at("auth_denied").get<int>(), 1);
  EXPECT_GE(acc.at("transport").at("handshake_failed").get<int>(), 1);
  fs::remove_all(run);
  fs::remove_all(keys);
}

}  // namespace
}  // namespace macmappo
