#include "common/codec.h"

#include <cmath>
#include <cstring>
#include <map>

#include "proto/macmappo.pb.h"

namespace macmappo::common {
namespace {

namespace pb = ::macmappo::v1;

void PutF32(const std::vector<float>& v, pb::Tensor* t) {
  t->add_shape(static_cast<int64_t>(v.size()));
  t->set_dtype(pb::DTYPE_FLOAT32);
  t->set_data(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));
}

// "" and the floats, or why the tensor is not a float32 vector of length `n`.
std::string GetF32(const pb::Tensor& t, int n, const char* what, std::vector<float>& out) {
  if (t.dtype() != pb::DTYPE_FLOAT32) return std::string(what) + ": dtype is not float32";
  if (t.shape_size() != 1 || t.shape(0) != n) {
    return std::string(what) + ": shape does not match the spec (want [" + std::to_string(n) + "])";
  }
  if (t.data().size() != static_cast<size_t>(n) * sizeof(float)) {
    return std::string(what) + ": data size does not match its shape";
  }
  out.resize(static_cast<size_t>(n));
  std::memcpy(out.data(), t.data().data(), t.data().size());
  for (float f : out) {
    if (!std::isfinite(f)) return std::string(what) + ": non-finite value";
  }
  return "";
}

void ToProto(const TaskSpec& s, pb::TaskSpec* p) {
  p->set_scenario(s.scenario);
  p->set_mode(s.mode);
  p->set_state_dim(s.state_dim);
  for (const AgentTaskSpec& a : s.agents) {
    pb::AgentSpec* pa = p->add_agents();
    pa->set_name(a.name);
    pa->set_team(a.team);
    pa->set_role(a.role);
    pa->set_obs_dim(a.obs_dim);
    pa->set_obs_offset(a.obs_offset);
    for (const ActionHead& h : a.heads) {
      pb::ActionHead* ph = pa->add_heads();
      ph->set_kind(h.kind == HeadKind::kGaussian ? pb::HEAD_KIND_GAUSSIAN : pb::HEAD_KIND_CATEGORICAL);
      ph->set_size(h.size);
      ph->set_meaning(h.meaning);
    }
  }
}

std::string FromProto(const pb::TaskSpec& p, TaskSpec& s) {
  s = TaskSpec{};
  s.scenario = p.scenario();
  s.mode = p.mode();
  s.state_dim = p.state_dim();
  if (p.agents_size() > 4096) return "spec has too many agents";
  for (const pb::AgentSpec& pa : p.agents()) {
    AgentTaskSpec a;
    a.name = pa.name();
    a.team = pa.team();
    a.role = pa.role();
    a.obs_dim = pa.obs_dim();
    a.obs_offset = pa.obs_offset();
    for (const pb::ActionHead& ph : pa.heads()) {
      if (ph.kind() == pb::HEAD_KIND_UNSPECIFIED) return "spec action head kind unspecified";
      a.heads.push_back(ActionHead{ph.kind() == pb::HEAD_KIND_GAUSSIAN ? HeadKind::kGaussian
                                                                         : HeadKind::kCategorical,
                                   ph.size(), ph.meaning()});
    }
    s.agents.push_back(std::move(a));
  }
  return "";
}

pb::EndReason ToProto(EndReason r) {
  switch (r) {
    case EndReason::kReached: return pb::END_REASON_REACHED;
    case EndReason::kTimedOut: return pb::END_REASON_TIMED_OUT;
    case EndReason::kEpisodeEnd: return pb::END_REASON_EPISODE_END;
    case EndReason::kUnspecified: break;
  }
  return pb::END_REASON_UNSPECIFIED;
}

std::string Serialize(const google::protobuf::Message& m) {
  std::string out;
  m.SerializeToString(&out);
  return out;
}

bool Finite(double x) { return std::isfinite(x); }

std::string DecodeTransition(const pb::Transition& p, const TaskSpec* spec, MacroTransition& t) {
  t.agent = p.agent();
  t.seq = p.seq();
  t.policy_version = p.policy_version();
  t.start_t = p.start_t();
  t.duration = p.duration();
  t.log_prob = p.log_prob();
  t.reward = p.reward();
  t.reward_undiscounted = p.reward_undiscounted();
  t.cost = p.cost();
  t.cost_undiscounted = p.cost_undiscounted();
  t.gamma_pow = p.gamma_pow();
  t.terminated = p.terminated();
  t.truncated = p.truncated();
  switch (p.reason()) {
    case pb::END_REASON_REACHED: t.reason = EndReason::kReached; break;
    case pb::END_REASON_TIMED_OUT: t.reason = EndReason::kTimedOut; break;
    case pb::END_REASON_EPISODE_END: t.reason = EndReason::kEpisodeEnd; break;
    default: return "transition end reason unspecified";
  }
  if (t.duration < 1) return "transition duration < 1";
  if (t.seq < 0 || t.start_t < 0) return "transition seq / start_t negative";
  if (!(t.gamma_pow >= 0.0 && t.gamma_pow <= 1.0)) return "transition gamma_pow outside [0, 1]";
  if (!Finite(t.reward) || !Finite(t.reward_undiscounted) || !Finite(t.cost) ||
      !Finite(t.cost_undiscounted) || !std::isfinite(t.log_prob)) {
    return "transition has a non-finite reward, cost or log-prob";
  }
  if (spec == nullptr) return "";
  if (t.agent < 0 || t.agent >= spec->num_agents()) return "transition agent index out of range";
  const AgentTaskSpec& a = spec->agents[t.agent];
  std::string e;
  if (!(e = GetF32(p.obs(), a.obs_dim, "obs", t.obs)).empty()) return e;
  if (!(e = GetF32(p.state(), spec->state_dim, "state", t.state)).empty()) return e;
  if (!(e = GetF32(p.action(), a.action_dim(), "action", t.action)).empty()) return e;
  if (p.next_from_successor()) return "";  // filled from the successor after the episode decodes
  if (!(e = GetF32(p.next_obs(), a.obs_dim, "next_obs", t.next_obs)).empty()) return e;
  if (!(e = GetF32(p.next_state(), spec->state_dim, "next_state", t.next_state)).empty()) return e;
  return "";
}

template <typename Vec>
bool AllFinite(const Vec& v) {
  for (double x : v) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

}  // namespace

std::string EncodeRollout(const RolloutMessage& m) { return EncodeRollout(m, m.episodes); }

std::string EncodeRollout(const RolloutMessage& m, const std::vector<EpisodeRecord>& episodes) {
  pb::WorkerMessage w;
  w.set_schema_version(kSchemaVersion);
  pb::RolloutBatch* b = w.mutable_rollout();
  b->set_worker_id(m.worker_id);
  b->set_batch_seq(m.batch_seq);
  b->set_sent_transitions_total(m.sent_transitions_total);
  for (const EpisodeRecord& ep : episodes) {
    pb::Episode* pe = b->add_episodes();
    pe->set_env_id(ep.stats.env_id);
    pe->set_episode_id(ep.stats.episode_id);
    // each agent's successor within the episode: its next obs / state need not travel twice
    std::map<std::pair<int32_t, int32_t>, size_t> by_seq;  // (agent, seq) -> index
    for (size_t a = 0; a < ep.transitions.size(); ++a) by_seq[{ep.transitions[a].agent, ep.transitions[a].seq}] = a;
    std::vector<const MacroTransition*> successor(ep.transitions.size(), nullptr);
    for (size_t a = 0; a < ep.transitions.size(); ++a) {
      const MacroTransition& x = ep.transitions[a];
      const auto it = by_seq.find({x.agent, x.seq + 1});
      if (it == by_seq.end()) continue;
      const MacroTransition& y = ep.transitions[it->second];
      if (y.obs == x.next_obs && y.state == x.next_state) successor[a] = &y;
    }
    for (size_t k = 0; k < ep.transitions.size(); ++k) {
      const MacroTransition& t = ep.transitions[k];
      pb::Transition* pt = pe->add_transitions();
      pt->set_agent(t.agent);
      pt->set_seq(t.seq);
      pt->set_policy_version(t.policy_version);
      pt->set_start_t(t.start_t);
      pt->set_duration(t.duration);
      PutF32(t.obs, pt->mutable_obs());
      PutF32(t.state, pt->mutable_state());
      PutF32(t.action, pt->mutable_action());
      pt->set_log_prob(t.log_prob);
      pt->set_reward(t.reward);
      pt->set_reward_undiscounted(t.reward_undiscounted);
      pt->set_cost(t.cost);
      pt->set_cost_undiscounted(t.cost_undiscounted);
      pt->set_gamma_pow(t.gamma_pow);
      pt->set_terminated(t.terminated);
      pt->set_truncated(t.truncated);
      pt->set_reason(ToProto(t.reason));
      if (successor[k] != nullptr) {
        pt->set_next_from_successor(true);
      } else {
        PutF32(t.next_obs, pt->mutable_next_obs());
        PutF32(t.next_state, pt->mutable_next_state());
      }
    }
    pb::EpisodeStats* s = pe->mutable_stats();
    s->set_length(ep.stats.length);
    for (double r : ep.stats.returns) s->add_returns(r);
    for (double r : ep.stats.env_returns) s->add_env_returns(r);
    for (double c : ep.stats.costs) s->add_costs(c);
    for (int k : ep.stats.macro_actions) s->add_macro_actions(k);
    s->set_team_return(ep.stats.team_return);
    s->set_collisions(ep.stats.collisions);
    s->set_evaluation(ep.stats.evaluation);
    s->set_terminated(ep.stats.terminated);
    s->set_truncated(ep.stats.truncated);
  }
  return Serialize(w);
}

std::string EncodeHeartbeat(const HeartbeatMessage& m) {
  pb::WorkerMessage w;
  w.set_schema_version(kSchemaVersion);
  pb::Heartbeat* h = w.mutable_heartbeat();
  h->set_worker_id(m.worker_id);
  h->set_policy_version(m.policy_version);
  h->set_sent_transitions_total(m.sent_transitions_total);
  h->set_env_steps_total(m.env_steps_total);
  return Serialize(w);
}

std::string EncodeGoodbye(const GoodbyeMessage& m) {
  pb::WorkerMessage w;
  w.set_schema_version(kSchemaVersion);
  w.mutable_goodbye()->set_worker_id(m.worker_id);
  w.mutable_goodbye()->set_sent_transitions_total(m.sent_transitions_total);
  w.mutable_goodbye()->set_versions_received(m.versions_received);
  w.mutable_goodbye()->set_last_version(m.last_version);
  w.mutable_goodbye()->set_dropped_buffer(m.dropped_buffer);
  w.mutable_goodbye()->set_first_version(m.first_version);
  return Serialize(w);
}

std::string DecodeWorkerMessage(std::string_view bytes, const TaskSpec* spec,
                                WorkerMessageDecoded& out) {
  out = WorkerMessageDecoded{};
  pb::WorkerMessage w;
  if (!w.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) return "does not parse";
  if (w.schema_version() != kSchemaVersion) {
    return "schema version " + std::to_string(w.schema_version()) + " (expected " +
           std::to_string(kSchemaVersion) + ")";
  }
  if (w.has_heartbeat()) {
    const pb::Heartbeat& h = w.heartbeat();
    out.heartbeat = HeartbeatMessage{h.worker_id(), h.policy_version(), h.sent_transitions_total(),
                                     h.env_steps_total()};
    return "";
  }
  if (w.has_goodbye()) {
    const pb::Goodbye& g = w.goodbye();
    out.goodbye = GoodbyeMessage{g.worker_id(), g.sent_transitions_total(), g.versions_received(),
                                 g.last_version(), g.dropped_buffer(), g.first_version()};
    return "";
  }
  if (!w.has_rollout()) return "empty message";
  const pb::RolloutBatch& b = w.rollout();
  RolloutMessage m;
  m.worker_id = b.worker_id();
  m.batch_seq = b.batch_seq();
  m.sent_transitions_total = b.sent_transitions_total();
  const size_t n_agents = spec ? static_cast<size_t>(spec->num_agents()) : 0;
  for (const pb::Episode& pe : b.episodes()) {
    EpisodeRecord ep;
    ep.stats.env_id = pe.env_id();
    ep.stats.episode_id = pe.episode_id();
    const pb::EpisodeStats& s = pe.stats();
    ep.stats.length = s.length();
    ep.stats.returns.assign(s.returns().begin(), s.returns().end());
    ep.stats.env_returns.assign(s.env_returns().begin(), s.env_returns().end());
    ep.stats.costs.assign(s.costs().begin(), s.costs().end());
    ep.stats.macro_actions.assign(s.macro_actions().begin(), s.macro_actions().end());
    ep.stats.team_return = s.team_return();
    ep.stats.collisions = s.collisions();
    ep.stats.evaluation = s.evaluation();
    ep.stats.terminated = s.terminated();
    ep.stats.truncated = s.truncated();
    if (ep.stats.length < 1) return "episode length < 1";
    if (!AllFinite(ep.stats.returns) || !AllFinite(ep.stats.env_returns) ||
        !AllFinite(ep.stats.costs) || !std::isfinite(ep.stats.team_return)) {
      return "episode stats have non-finite values";
    }
    if (spec != nullptr && (ep.stats.returns.size() != n_agents || ep.stats.costs.size() != n_agents ||
                            ep.stats.env_returns.size() != n_agents ||
                            ep.stats.macro_actions.size() != n_agents)) {
      return "episode stats are not sized for the task's " + std::to_string(n_agents) + " agents";
    }
    if (spec != nullptr && pe.transitions_size() > 64 * ep.stats.length * static_cast<int>(n_agents) + 64) {
      return "episode has more transitions than its length allows";
    }
    ep.transitions.resize(static_cast<size_t>(pe.transitions_size()));
    for (int k = 0; k < pe.transitions_size(); ++k) {
      MacroTransition& t = ep.transitions[static_cast<size_t>(k)];
      t.env_id = ep.stats.env_id;
      t.episode_id = ep.stats.episode_id;
      if (std::string e = DecodeTransition(pe.transitions(k), spec, t); !e.empty()) return e;
    }
    // next obs / state that travelled only once, as the successor's obs / state
    std::map<std::pair<int32_t, int32_t>, size_t> by_seq;  // (agent, seq) -> index
    for (size_t k = 0; k < ep.transitions.size(); ++k) by_seq[{ep.transitions[k].agent, ep.transitions[k].seq}] = k;
    for (int k = 0; k < pe.transitions_size(); ++k) {
      if (!pe.transitions(k).next_from_successor()) continue;
      MacroTransition& t = ep.transitions[static_cast<size_t>(k)];
      const auto it = by_seq.find({t.agent, t.seq + 1});
      if (it == by_seq.end()) return "transition says next_from_successor but has no successor";
      const MacroTransition& succ = ep.transitions[it->second];
      t.next_obs = succ.obs;
      t.next_state = succ.state;
    }
    m.episodes.push_back(std::move(ep));
  }
  out.rollout = std::move(m);
  return "";
}

std::string EncodeConfigRequest(const ConfigRequestMessage& m) {
  pb::Request r;
  r.set_schema_version(kSchemaVersion);
  r.mutable_config()->set_build_version(m.build_version);
  r.mutable_config()->set_requested_worker_id(m.requested_worker_id);
  return Serialize(r);
}

std::string EncodeHello(const HelloMessage& m) {
  pb::Request r;
  r.set_schema_version(kSchemaVersion);
  pb::WorkerHello* h = r.mutable_hello();
  h->set_worker_id(m.worker_id);
  h->set_build_version(m.build_version);
  h->set_scenario(m.scenario);
  for (const auto& [k, v] : m.params) (*h->mutable_params())[k] = v;
  ToProto(m.spec, h->mutable_spec());
  return Serialize(r);
}

std::string EncodeConfigReply(const ConfigReplyMessage& m) {
  pb::Reply r;
  r.set_schema_version(kSchemaVersion);
  pb::ConfigReply* c = r.mutable_config();
  c->set_accepted(m.accepted);
  c->set_reason(m.reason);
  c->set_worker_id(m.worker_id);
  for (const auto& [k, v] : m.run_config) (*c->mutable_run_config())[k] = v;
  c->set_num_envs(m.num_envs);
  c->set_base_seed(m.base_seed);
  c->set_env_steps_per_version(m.env_steps_per_version);
  c->set_learner_id(m.learner_id);
  return Serialize(r);
}

namespace {
void ToProto(const WeightsMessage& m, pb::WeightsUpdate* w) {
  w->set_version(m.version);
  w->set_actor_blob(m.actor_blob);
  w->set_eval_round(m.eval_round);
  w->set_eval_episodes(m.eval_episodes);
}
WeightsMessage FromProto(const pb::WeightsUpdate& w) {
  return WeightsMessage{w.version(), w.actor_blob(), w.eval_round(), w.eval_episodes()};
}
}  // namespace

std::string EncodeHelloReply(const HelloReplyMessage& m) {
  pb::Reply r;
  r.set_schema_version(kSchemaVersion);
  pb::HelloReply* h = r.mutable_hello();
  h->set_accepted(m.accepted);
  h->set_reason(m.reason);
  ToProto(m.weights, h->mutable_weights());
  return Serialize(r);
}

std::string DecodeRequest(std::string_view bytes, RequestDecoded& out) {
  out = RequestDecoded{};
  pb::Request r;
  if (!r.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) return "does not parse";
  if (r.schema_version() != kSchemaVersion) return "schema version " + std::to_string(r.schema_version());
  if (r.has_config()) {
    out.config = ConfigRequestMessage{r.config().build_version(), r.config().requested_worker_id()};
    return "";
  }
  if (!r.has_hello()) return "empty request";
  HelloMessage h;
  h.worker_id = r.hello().worker_id();
  h.build_version = r.hello().build_version();
  h.scenario = r.hello().scenario();
  for (const auto& [k, v] : r.hello().params()) h.params[k] = v;
  if (std::string e = FromProto(r.hello().spec(), h.spec); !e.empty()) return e;
  out.hello = std::move(h);
  return "";
}

std::string DecodeReply(std::string_view bytes, ReplyDecoded& out) {
  out = ReplyDecoded{};
  pb::Reply r;
  if (!r.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) return "does not parse";
  if (r.schema_version() != kSchemaVersion) return "schema version " + std::to_string(r.schema_version());
  if (r.has_config()) {
    ConfigReplyMessage c;
    c.accepted = r.config().accepted();
    c.reason = r.config().reason();
    c.worker_id = r.config().worker_id();
    for (const auto& [k, v] : r.config().run_config()) c.run_config[k] = v;
    c.num_envs = r.config().num_envs();
    c.base_seed = r.config().base_seed();
    c.env_steps_per_version = r.config().env_steps_per_version();
    c.learner_id = r.config().learner_id();
    out.config = std::move(c);
    return "";
  }
  if (!r.has_hello()) return "empty reply";
  out.hello = HelloReplyMessage{r.hello().accepted(), r.hello().reason(), FromProto(r.hello().weights())};
  return "";
}

std::string EncodeWeightsBroadcast(const WeightsMessage& m) {
  pb::LearnerBroadcast b;
  b.set_schema_version(kSchemaVersion);
  ToProto(m, b.mutable_weights());
  return Serialize(b);
}

std::string EncodeStopBroadcast(const std::string& reason) {
  pb::LearnerBroadcast b;
  b.set_schema_version(kSchemaVersion);
  b.mutable_stop()->set_reason(reason);
  return Serialize(b);
}

std::string EncodeLearnerHeartbeat(const LearnerHeartbeatMessage& m) {
  pb::LearnerBroadcast b;
  b.set_schema_version(kSchemaVersion);
  b.mutable_heartbeat()->set_learner_id(m.learner_id);
  b.mutable_heartbeat()->set_version(m.version);
  return Serialize(b);
}

std::string DecodeBroadcast(std::string_view bytes, BroadcastDecoded& out) {
  out = BroadcastDecoded{};
  pb::LearnerBroadcast b;
  if (!b.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) return "does not parse";
  if (b.schema_version() != kSchemaVersion) return "schema version " + std::to_string(b.schema_version());
  if (b.has_weights()) {
    out.weights = FromProto(b.weights());
    return "";
  }
  if (b.has_stop()) {
    out.stop_reason = b.stop().reason();
    return "";
  }
  if (b.has_heartbeat()) {
    out.heartbeat = LearnerHeartbeatMessage{b.heartbeat().learner_id(), b.heartbeat().version()};
    return "";
  }
  return "empty broadcast";
}

}  // namespace macmappo::common
