#include "actor/worker/worker_process.h"

#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <memory>
#include <optional>
#include <thread>

#include "actor/macro/env_settings.h"
#include "actor/worker/local_workers.h"
#include "actor/worker/rollout_worker.h"
#include "common/codec.h"
#include "common/policy_overrides.h"

namespace macmappo::actor {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// Sends `request` until a reply comes or the deadline passes, backing off between tries.
std::optional<common::ReplyDecoded> AskLearner(common::WorkerTransport& t, const std::string& request,
                                               Clock::time_point deadline, const std::atomic<bool>* stop) {
  int backoff_ms = 100;
  while (Clock::now() < deadline && !(stop && stop->load()) && !t.refused()) {
    if (auto bytes = t.Request(request, milliseconds(1000))) {
      common::ReplyDecoded reply;
      if (const std::string e = common::DecodeReply(*bytes, reply); !e.empty()) {
        spdlog::error("worker: bad reply from the learner: {}", e);
        return std::nullopt;
      }
      return reply;
    }
    std::this_thread::sleep_for(milliseconds(backoff_ms));  // back-off before retrying, not sync
    backoff_ms = std::min(backoff_ms * 2, 2000);
  }
  return std::nullopt;
}

// Where a worker's transitions are: pending in its outgoing buffer (oldest episode first), sent,
// or dropped from the full buffer; every transition it created (finished_transitions + those of
// running episodes) ends as one of them, or unfinished at the stop.
struct OutgoingBuffer {
  std::vector<common::EpisodeRecord> pending;
  int64_t pending_transitions = 0, sent_total = 0, batch_seq = 0, dropped_buffer = 0;
  int64_t finished_transitions = 0;  // transitions of finished training episodes
  Clock::time_point first_pending{};
  bool dropping = false;             // the buffer overflowed since the last successful send
  bool dropping_since_fail = false;  // a send failed since the last successful one
  Clock::time_point last_failed_send{};
};

// One worker process: registration, then the loop (broadcasts, registering again, pacing, one
// decision round, the buffer, the heartbeat), then the goodbye. Every method runs on the
// caller's thread.
class WorkerProcess {
 public:
  WorkerProcess(const WorkerProcessConfig& cfg, const std::atomic<bool>* stop);
  int Run();

 private:
  bool Stopped() const { return stop_ != nullptr && stop_->load(); }
  // registration
  bool AskForSettings();
  void BuildEnvs();
  bool SayHello();
  bool RegisterAgain();
  // the loop's steps
  void ApplyBroadcasts();
  void ApplyWeights(const common::WeightsMessage& w);
  bool WaitForGrant(bool grant_used);
  void StepEnvs(bool start_episodes);
  void DropOverflow();
  void Flush(bool force);
  void MaybeSendHeartbeat();
  // the stop
  void SayGoodbye();

  const WorkerProcessConfig& cfg_;
  const std::atomic<bool>* stop_;
  common::WorkerTransport transport_;
  Clock::time_point deadline_;
  // the run, as the learner gave it
  common::ConfigReplyMessage run_;
  std::string scenario_;
  macro::EnvAndMacroConfig env_cfg_;
  common::PolicyConfig policy_;
  WorkerConfig wc_;
  std::unique_ptr<RolloutWorker> worker_;
  common::HelloMessage hello_;
  uint64_t learner_id_ = 0;
  // weights and evaluation rounds
  int64_t versions_received_ = 1, first_version_ = 0;
  uint32_t eval_round_ = 0, eval_episodes_ = 0;
  Clock::time_point last_broadcast_;
  bool need_register_ = false;
  // Pacing: a paced worker steps while the env steps of training episodes it finished since it
  // registered are below its grant, which the learner raises as it trains on what the fleet
  // handed in (proto WorkerGrant); the grant comes in the hello reply, then in the learner's
  // heartbeats (grants of another registration are not this one's).
  bool paced_ = false;
  uint32_t registration_ = 0;
  int64_t granted_ = 0;
  int64_t finished_steps_ = 0;            // env steps of finished training episodes
  int64_t finished_at_registration_ = 0;  // finished_steps_ when it (re)registered
  bool pausing_ = false;
  Clock::time_point paused_since_{};
  std::optional<std::string> pushed_back_;  // a broadcast received while pausing
  // the outgoing buffer and the control messages
  OutgoingBuffer out_;
  std::vector<FinishedEpisode> finished_;
  Clock::time_point last_heartbeat_, last_poll_{};
  bool stopping_ = false;
  std::string stop_reason_ = "local stop";
  // where the loop's time goes
  double step_s_ = 0.0, encode_s_ = 0.0, send_s_ = 0.0, paused_s_ = 0.0;
};

}  // namespace

WorkerProcess::WorkerProcess(const WorkerProcessConfig& cfg, const std::atomic<bool>* stop)
    : cfg_(cfg),
      stop_(stop),
      transport_(cfg.connect, cfg.transport),
      deadline_(Clock::now() +
                std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(cfg.connect_deadline_s))) {}

int WorkerProcess::Run() {
  // 1. the run's settings, 2. hello with the spec (the reply carries the current weights)
  if (!AskForSettings()) return 1;
  BuildEnvs();
  if (!SayHello()) return 1;
  // 3. step, push, apply weights
  last_heartbeat_ = Clock::now();
  const Clock::time_point loop_start = Clock::now();
  while (!stopping_ && !Stopped()) {
    ApplyBroadcasts();
    if (stopping_) break;
    // a restarted learner (new id) or a silent one: register again, keeping envs and buffer
    if (need_register_ || Clock::now() - last_broadcast_ > std::chrono::duration<double>(cfg_.learner_timeout_s)) {
      if (!RegisterAgain()) {
        if (Stopped()) break;
        return 1;
      }
    }
    const bool grant_used = paced_ && finished_steps_ - finished_at_registration_ >= granted_;
    if (WaitForGrant(grant_used)) continue;
    StepEnvs(/*start_episodes=*/!grant_used);
    DropOverflow();
    Flush(false);
    MaybeSendHeartbeat();
  }
  SayGoodbye();
  const double loop_s = std::max(1e-9, std::chrono::duration<double>(Clock::now() - loop_start).count());
  spdlog::info("worker {}: time: stepping {:.0f}%, encoding {:.0f}%, sending {:.0f}%, waiting for a grant {:.0f}%, "
               "the rest (control) {:.0f}%",
               wc_.worker_id, 100 * step_s_ / loop_s, 100 * encode_s_ / loop_s, 100 * send_s_ / loop_s,
               100 * paused_s_ / loop_s,
               100 * std::max(0.0, loop_s - step_s_ - encode_s_ - send_s_ - paused_s_) / loop_s);
  return 0;
}

bool WorkerProcess::AskForSettings() {
  common::ConfigRequestMessage creq;
  creq.requested_worker_id = cfg_.worker_id;
  const auto creply = AskLearner(transport_, common::EncodeConfigRequest(creq), deadline_, stop_);
  if (!creply || !creply->config) {
    if (transport_.refused()) {
      spdlog::error("worker: {} at {}; giving up", transport_.refusal(), cfg_.connect);
    } else {
      spdlog::error("worker: no learner answered at {} within {:.0f} s; giving up", cfg_.connect,
                    cfg_.connect_deadline_s);
    }
    return false;
  }
  if (!creply->config->accepted) {
    spdlog::error("worker: the learner refused: {}", creply->config->reason);
    return false;
  }
  run_ = *creply->config;
  return true;
}

void WorkerProcess::BuildEnvs() {
  // the run's settings: the scenario, the policy's and the env's and macro layer's keys
  common::KeyValues kv = run_.run_config;
  scenario_ = kv.count("scenario") ? kv["scenario"] : "";
  kv.erase("scenario");
  common::ApplyPolicyOverrides(kv, policy_);
  env_cfg_ = macro::ParseEnvAndMacro(scenario_, kv);
  wc_.worker_id = run_.worker_id;
  wc_.num_envs = run_.num_envs;
  wc_.base_seed = run_.base_seed;
  worker_ = std::make_unique<RolloutWorker>(scenario_, env_cfg_.params, env_cfg_.macro, wc_, policy_);
  spdlog::info("worker {}: {} with {} envs, seeds {}..{}", wc_.worker_id, scenario_, wc_.num_envs,
               wc_.base_seed + static_cast<uint64_t>(wc_.worker_id) * wc_.num_envs,
               wc_.base_seed + static_cast<uint64_t>(wc_.worker_id + 1) * wc_.num_envs - 1);
}

bool WorkerProcess::SayHello() {
  hello_.worker_id = wc_.worker_id;
  hello_.scenario = scenario_;
  hello_.params = env::ScenarioParamsToKeyValues(scenario_, env_cfg_.params);
  hello_.spec = worker_->task();
  const auto hreply = AskLearner(transport_, common::EncodeHello(hello_), deadline_, stop_);
  if (!hreply || !hreply->hello || !hreply->hello->accepted) {
    spdlog::error("worker {}: hello refused: {}", wc_.worker_id,
                  hreply && hreply->hello ? hreply->hello->reason : "no answer");
    return false;
  }
  const common::HelloReplyMessage& h = *hreply->hello;
  worker_->LoadWeights(common::WeightsBlob::Parse(h.weights.actor_blob));
  first_version_ = worker_->policy_version();
  learner_id_ = run_.learner_id;
  last_broadcast_ = Clock::now();
  eval_round_ = h.weights.eval_round;
  eval_episodes_ = h.weights.eval_episodes;
  paced_ = run_.paced;
  registration_ = h.registration;
  granted_ = h.granted_env_steps;
  return true;
}

bool WorkerProcess::RegisterAgain() {
  spdlog::warn("worker {}: {}; registering again", wc_.worker_id,
               need_register_ ? "the learner restarted" : "no word from the learner");
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(cfg_.connect_deadline_s));
  // the settings (a returning worker whose id the learner handed to another takes a new one)
  const auto c2 = AskLearner(
      transport_, common::EncodeConfigRequest({common::BuildVersion(), wc_.worker_id, learner_id_}), until, stop_);
  if (c2 && c2->config && c2->config->accepted && c2->config->worker_id != wc_.worker_id) {
    spdlog::warn("worker {}: the learner holds id {} for another worker; this worker is worker {} now",
                 wc_.worker_id, wc_.worker_id, c2->config->worker_id);
    wc_.worker_id = c2->config->worker_id;
    worker_->set_worker_id(wc_.worker_id);
    hello_.worker_id = wc_.worker_id;
  }
  // the hello
  const auto h2 = c2 && c2->config && c2->config->accepted
                      ? AskLearner(transport_, common::EncodeHello(hello_), until, stop_)
                      : std::nullopt;
  if (!h2 || !h2->hello || !h2->hello->accepted) {
    if (Stopped()) return false;
    if (transport_.refused()) {
      spdlog::error("worker {}: {} at {}; exiting", wc_.worker_id, transport_.refusal(), cfg_.connect);
    } else {
      spdlog::error("worker {}: the learner at {} is gone (no answer within {:.0f} s); exiting", wc_.worker_id,
                    cfg_.connect, cfg_.connect_deadline_s);
    }
    return false;
  }
  learner_id_ = c2->config->learner_id;
  worker_->LoadWeights(common::WeightsBlob::Parse(h2->hello->weights.actor_blob));
  ++versions_received_;
  eval_round_ = h2->hello->weights.eval_round;
  paced_ = c2->config->paced;
  registration_ = h2->hello->registration;
  granted_ = h2->hello->granted_env_steps;
  finished_at_registration_ = finished_steps_;
  // the new learner accounts from zero: of what this worker created, the episodes still in its
  // buffer and those running now are the new learner's, the rest was the old one's
  out_.sent_total = 0;
  out_.batch_seq = 0;
  out_.finished_transitions = out_.pending_transitions;
  out_.dropped_buffer = 0;
  last_broadcast_ = Clock::now();
  need_register_ = false;
  spdlog::info("worker {}: registered again at version {}", wc_.worker_id, worker_->policy_version());
  return true;
}

void WorkerProcess::ApplyBroadcasts() {
  // newest weights and control messages, between steps only; a look costs a system call, so at
  // most one per millisecond (a decision round takes ~0.1 ms)
  const Clock::time_point now = Clock::now();
  const bool look = pushed_back_ || now - last_poll_ >= milliseconds(1);
  if (!look) return;
  last_poll_ = now;
  for (;;) {
    std::optional<std::string> b;
    if (pushed_back_) {
      b = std::move(pushed_back_);
      pushed_back_.reset();
    } else {
      b = transport_.PollBroadcast(milliseconds(0));
    }
    if (!b) return;
    common::BroadcastDecoded msg;
    if (!common::DecodeBroadcast(*b, msg).empty()) continue;
    last_broadcast_ = Clock::now();
    if (msg.heartbeat && msg.heartbeat->learner_id != learner_id_) {
      need_register_ = true;  // a different learner process answers at this address now
      continue;
    }
    if (msg.heartbeat) {
      for (const common::WorkerGrant& g : msg.heartbeat->grants) {
        if (g.worker_id == wc_.worker_id && g.registration == registration_) granted_ = std::max(granted_, g.env_steps);
      }
      continue;
    }
    if (msg.stop_reason) {
      stopping_ = true;
      stop_reason_ = *msg.stop_reason;
      return;
    }
    if (msg.weights && msg.weights->version > worker_->policy_version()) ApplyWeights(*msg.weights);
  }
}

void WorkerProcess::ApplyWeights(const common::WeightsMessage& w) {
  worker_->LoadWeights(common::WeightsBlob::Parse(w.actor_blob));
  ++versions_received_;
  if (w.eval_round <= eval_round_) return;
  // a new evaluation round: deterministic episodes, seeds disjoint from training seeds
  eval_round_ = w.eval_round;
  eval_episodes_ = w.eval_episodes;
  std::vector<FinishedEpisode> evals;
  worker_->Evaluate(static_cast<int>(eval_episodes_),
                    1000000000ULL + eval_round_ * 10007ULL + static_cast<uint64_t>(wc_.worker_id) * 101ULL, evals);
  for (auto& e : evals) {
    common::EpisodeRecord r;
    r.stats = e.stats;
    r.stats.evaluation = true;
    r.stats.eval_round = eval_round_;
    out_.pending.push_back(std::move(r));
  }
  if (out_.first_pending == Clock::time_point{}) out_.first_pending = Clock::now();
}

bool WorkerProcess::WaitForGrant(bool grant_used) {
  // on-policy pacing: once it finished its grant, the worker finishes the episodes it has running
  // and starts none (an episode left half-done during a wait would carry the weights of its
  // start, versions old, into the batch it finally lands in), then waits for the learner to
  // grant more
  if (grant_used && !worker_->EpisodesRunning()) {
    if (!pausing_) {
      pausing_ = true;
      paused_since_ = Clock::now();
    }
    Flush(true);
    if (auto b = transport_.PollBroadcast(milliseconds(100))) pushed_back_ = std::move(*b);
    MaybeSendHeartbeat();
    return true;
  }
  if (pausing_) {
    pausing_ = false;
    paused_s_ += std::chrono::duration<double>(Clock::now() - paused_since_).count();
  }
  return false;
}

void WorkerProcess::StepEnvs(bool start_episodes) {
  // one decision round over every env (past the grant: over the envs inside an episode)
  finished_.clear();
  const auto ts = Clock::now();
  worker_->Step(finished_, start_episodes);
  step_s_ += std::chrono::duration<double>(Clock::now() - ts).count();
  for (FinishedEpisode& f : finished_) {
    if (out_.pending.empty()) out_.first_pending = Clock::now();
    common::EpisodeRecord r;
    r.stats = f.stats;
    r.transitions = std::move(f.transitions);
    finished_steps_ += f.stats.length;
    out_.pending_transitions += static_cast<int64_t>(r.transitions.size());
    out_.finished_transitions += static_cast<int64_t>(r.transitions.size());
    out_.pending.push_back(std::move(r));
  }
}

void WorkerProcess::DropOverflow() {
  // bounded buffer: drop the oldest episodes and count them
  while (out_.pending_transitions > cfg_.max_pending_transitions && !out_.pending.empty()) {
    if (!out_.dropping) {
      spdlog::warn("worker {}: outgoing buffer full ({} transitions, the learner is not taking them); dropping "
                   "the oldest episodes",
                   wc_.worker_id, out_.pending_transitions);
      out_.dropping = true;
    }
    out_.pending_transitions -= static_cast<int64_t>(out_.pending.front().transitions.size());
    out_.dropped_buffer += static_cast<int64_t>(out_.pending.front().transitions.size());
    out_.pending.erase(out_.pending.begin());
  }
}

void WorkerProcess::Flush(bool force) {
  if (out_.pending.empty()) return;
  const bool due = force || out_.pending_transitions >= cfg_.flush_transitions ||
                   Clock::now() - out_.first_pending >= milliseconds(cfg_.flush_ms);
  if (!due) return;
  // once a send timed out (the learner is not taking data: partition, or gone), retry without
  // blocking and at most every flush_ms, so stepping goes on and the bounded buffer decides
  if (out_.dropping_since_fail && !force && Clock::now() - out_.last_failed_send < milliseconds(cfg_.flush_ms)) return;
  common::RolloutMessage m;
  m.worker_id = wc_.worker_id;
  m.batch_seq = out_.batch_seq;
  int64_t n = 0;
  for (const auto& e : out_.pending) n += static_cast<int64_t>(e.transitions.size());
  m.sent_transitions_total = out_.sent_total + n;
  const auto t0 = Clock::now();
  std::string bytes = common::EncodeRollout(m, out_.pending, &hello_.spec);
  const auto t1 = Clock::now();
  const bool sent = transport_.Send(std::move(bytes), /*wait=*/!out_.dropping_since_fail);
  encode_s_ += std::chrono::duration<double>(t1 - t0).count();
  send_s_ += std::chrono::duration<double>(Clock::now() - t1).count();
  if (!sent) {
    out_.dropping_since_fail = true;
    out_.last_failed_send = Clock::now();
    return;
  }
  if (out_.dropping) spdlog::info("worker {}: sending again ({} dropped so far)", wc_.worker_id, out_.dropped_buffer);
  out_.dropping = false;
  out_.dropping_since_fail = false;
  out_.sent_total += n;
  ++out_.batch_seq;
  out_.pending.clear();
  out_.pending_transitions = 0;
}

void WorkerProcess::MaybeSendHeartbeat() {
  // every transition is created (finished_transitions + the worker's unfinished ones) and then
  // sent, dropped from the full buffer, or still unfinished at the stop
  if (Clock::now() - last_heartbeat_ < std::chrono::duration<double>(cfg_.heartbeat_s)) return;
  transport_.Send(common::EncodeHeartbeat({wc_.worker_id, worker_->policy_version(), out_.sent_total,
                                           worker_->env_steps(),
                                           out_.finished_transitions + worker_->unfinished_transitions(),
                                           out_.dropped_buffer}));
  last_heartbeat_ = Clock::now();
}

void WorkerProcess::SayGoodbye() {
  // the last rollout and the goodbye are queued just before the process exits: give them up to
  // 2 s to leave (with the default linger 0 they were dropped at exit whenever the socket was
  // still busy with the previous message, and the learner missed the goodbye)
  transport_.SetLinger(std::chrono::milliseconds(2000));
  Flush(true);
  // what the learner would not take in time at the stop is lost like a full buffer's overflow
  for (const common::EpisodeRecord& e : out_.pending) out_.dropped_buffer += static_cast<int64_t>(e.transitions.size());
  out_.pending.clear();
  const int64_t unfinished = worker_->unfinished_transitions();
  transport_.Send(common::EncodeGoodbye({wc_.worker_id, out_.sent_total, versions_received_,
                                         worker_->policy_version(), out_.dropped_buffer, first_version_,
                                         out_.finished_transitions + unfinished, unfinished}));
  spdlog::info("worker {}: stopping ({}); sent {} transitions, dropped {} from a full buffer; peak RSS {:.0f} MB",
               wc_.worker_id, stop_reason_, out_.sent_total, out_.dropped_buffer,
               static_cast<double>(PeakRssKib(::getpid())) / 1024.0);
}

int RunWorkerProcess(const WorkerProcessConfig& cfg, const std::atomic<bool>* stop) {
  if (cfg.max_pending_transitions < cfg.flush_transitions) {
    throw std::invalid_argument("max_pending_transitions (" + std::to_string(cfg.max_pending_transitions) +
                                ") must be >= flush_transitions (" + std::to_string(cfg.flush_transitions) +
                                "): a batch must fit in the buffer");
  }
  WorkerProcess process(cfg, stop);
  return process.Run();
}

}  // namespace macmappo::actor
