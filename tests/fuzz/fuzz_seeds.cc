// Writes the fuzzers' seed corpora: one valid message of every kind each decoder takes, so
// mutation starts from real structure. Usage: fuzz_seeds DIR (writes DIR/<target>/seed_*).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/codec.h"
#include "common/weights_blob.h"
#include "fuzz_util.h"

namespace fs = std::filesystem;
using namespace macmappo::common;

namespace {

void Write(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / ("seed_" + name), std::ios::binary) << bytes;
}

MacroTransition Transition(const TaskSpec& spec, int agent, int seq) {
  const AgentTaskSpec& a = spec.agents[static_cast<size_t>(agent)];
  MacroTransition t;
  t.agent = agent;
  t.seq = seq;
  t.start_t = 3 * seq;
  t.duration = 3;
  t.state.assign(static_cast<size_t>(spec.state_dim), 0.5f * static_cast<float>(seq));
  t.next_state.assign(static_cast<size_t>(spec.state_dim), 0.5f * static_cast<float>(seq + 1));
  t.obs.assign(t.state.begin() + a.obs_offset, t.state.begin() + a.obs_offset + a.obs_dim);
  t.next_obs.assign(static_cast<size_t>(a.obs_dim), -1.0f);  // not the state block: travels
  t.action.assign(static_cast<size_t>(a.action_dim()), 0.25f);
  t.log_prob = -1.0f;
  t.reward = -0.5;
  t.reward_undiscounted = -0.5;
  t.gamma_pow = 0.97;
  t.truncated = seq == 1;
  t.reason = seq == 1 ? EndReason::kEpisodeEnd : EndReason::kReached;
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR\n");
    return 2;
  }
  const fs::path root = argv[1];
  const TaskSpec spec = macmappo::fuzz::Spec();
  RolloutMessage m;
  m.worker_id = 1;
  m.batch_seq = 2;
  m.sent_transitions_total = 6;
  EpisodeRecord ep;
  ep.stats.length = 6;
  ep.stats.returns = ep.stats.env_returns = ep.stats.costs = {-1.0, -2.0, 0.5};
  ep.stats.macro_actions = {2, 2, 2};
  ep.stats.truncated = true;
  for (int a = 0; a < 3; ++a) {
    for (int k = 0; k < 2; ++k) ep.transitions.push_back(Transition(spec, a, k));
  }
  m.episodes.push_back(ep);
  EpisodeRecord eval = ep;
  eval.transitions.clear();
  eval.stats.evaluation = true;
  m.episodes.push_back(eval);
  Write(root / "fuzz_worker_message", "rollout", EncodeRollout(m, &spec));
  Write(root / "fuzz_worker_message", "rollout_no_spec", EncodeRollout(m));
  Write(root / "fuzz_worker_message", "heartbeat", EncodeHeartbeat({1, 3, 6, 600, 9, 0}));
  Write(root / "fuzz_worker_message", "goodbye", EncodeGoodbye({1, 6, 4, 3, 0, 0, 9, 3}));

  WeightsBlob blob;
  blob.version = 3;
  blob.roles = {"good", "adversary"};
  blob.params = {{0.1f, 0.2f, 0.3f}, {-1.0f}};
  Write(root / "fuzz_weights_blob", "blob", blob.Serialize());
  const WeightsMessage w{3, blob.Serialize(), 1, 10};

  HelloMessage hello;
  hello.worker_id = 1;
  hello.scenario = "simple_spread";
  hello.params = {{"N", "3"}};
  hello.spec = spec;
  Write(root / "fuzz_request", "config", EncodeConfigRequest({BuildVersion(), 2}));
  Write(root / "fuzz_request", "hello", EncodeHello(hello));

  ConfigReplyMessage config;
  config.accepted = true;
  config.worker_id = 1;
  config.run_config = {{"scenario", "simple_spread"}, {"lr", "7e-4"}};
  config.num_envs = 4;
  config.paced = true;
  config.learner_id = 42;
  Write(root / "fuzz_reply", "config", EncodeConfigReply(config));
  Write(root / "fuzz_reply", "hello", EncodeHelloReply({true, "", w, 3, 800}));
  Write(root / "fuzz_reply", "refused", EncodeHelloReply({false, "spec differs", {}}));

  Write(root / "fuzz_broadcast", "weights", EncodeWeightsBroadcast(w));
  Write(root / "fuzz_broadcast", "stop", EncodeStopBroadcast("updates budget"));
  Write(root / "fuzz_broadcast", "heartbeat", EncodeLearnerHeartbeat({42, 3, {{0, 1, 400}, {1, 2, 800}}}));
  return 0;
}
