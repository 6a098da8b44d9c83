#include "learner/server.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>

#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "common/codec.h"
#include "learner/checkpoint.h"
#include "learner/episode_figures.h"
#include "learner/fleet_pacer.h"
#include "learner/group.h"
#include "learner/learner.h"
#include "learner/progress.h"
#include "learner/run_record.h"
#include "learner/worker_registry.h"

namespace macmappo::learner {
namespace {

namespace fs = std::filesystem;

constexpr uint64_t kRankSeedStride = 1ULL << 32;  // rank r's workers: base_seed + r x stride

double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// What every rank of a learner group must share: the build, the task and the training config.
common::KeyValues GroupIdentity(const common::TaskSpec& task, const common::KeyValues& run_config) {
  common::KeyValues id = run_config;
  id["(build)"] = common::BuildVersion();
  std::string t = task.scenario + "/" + task.mode + " state " + std::to_string(task.state_dim);
  for (const common::AgentTaskSpec& a : task.agents) {
    t += " " + a.name + ":" + a.role + ":" + std::to_string(a.obs_dim) + ":" + std::to_string(a.action_dim());
  }
  id["(task)"] = t;
  return id;
}

// A learner group's record: every rank's accounting (`all[r]`, "" for a rank that sent none),
// their totals summed, the group's counters.
nlohmann::json GroupAccounting(const std::vector<std::string>& all, const Learner& learner, const ServerConfig& sc,
                               int64_t env_steps_start, const std::string& group_error) {
  nlohmann::json g;
  g["group_size"] = sc.group.size;
  g["env_steps"] = learner.counters().env_steps;
  g["env_steps_start"] = env_steps_start;
  g["updates"] = learner.counters().updates;
  g["version"] = learner.counters().version;
  if (!group_error.empty()) g["group_error"] = group_error;
  nlohmann::json sum = nlohmann::json::object();
  int64_t trained = 0;
  std::vector<int> missing;
  for (size_t r = 0; r < all.size(); ++r) {
    if (all[r].empty()) {
      if (group_error.empty()) missing.push_back(static_cast<int>(r));
      continue;
    }
    const nlohmann::json j = nlohmann::json::parse(all[r]);
    g["ranks"][std::to_string(r)] = j;
    for (const auto& [k, v] : j["total"].items()) sum[k] = sum.value(k, int64_t{0}) + v.get<int64_t>();
    for (const auto& [id, w] : j["workers"].items()) g["workers"][std::to_string(r) + ":" + id] = w;
    trained += j["env_steps_trained"].get<int64_t>();
  }
  if (!group_error.empty() && all.size() == 1) {
    for (int r = 1; r < sc.group.size; ++r) missing.push_back(r);
  }
  g["total"] = sum;
  g["env_steps_trained"] = trained;
  if (!missing.empty()) g["ranks_missing"] = missing;
  return g;
}

// One learner process: its learner (a group's rank), the workers' socket, the fleet and the
// run's record. Run() is the loop: receive, pace and watch the fleet, update, report; then the
// stop: final checkpoint, drain, accounting. Every method runs on the caller's thread.
class LearnerServer {
 public:
  LearnerServer(const common::TaskSpec& task, const LearnerConfig& config, const ServerConfig& sc,
                const std::function<void()>& on_tick, const std::atomic<bool>* stop);
  int Run(ServerResult* result);

 private:
  // setup
  void FormGroupAndResume();
  void Bind();
  // the loop's steps
  std::string BudgetReached() const;
  void ReceiveOne();
  void WatchFleet();
  bool GroupAgreesToGoOn();
  UpdateStats UpdateAndBroadcast(double& update_s);
  void Report(const UpdateStats& st, double update_s);
  // requests and worker messages
  void HandleRequest(const std::string& bytes);
  common::ConfigReplyMessage ReplyToConfigRequest(const common::ConfigRequestMessage& req);
  common::HelloReplyMessage ReplyToHello(const common::HelloMessage& hello);
  void HandleWorkerMessage(const std::string& bytes);
  void TakeRollout(int id, WorkerAccount& a, const common::RolloutMessage& rollout);
  // the fleet's pacing and weights
  int64_t WaveEnvSteps() const;
  int64_t PaceTarget() const;
  void Grant();
  void MakeWeights();
  void PublishWeights();
  void PublishHeartbeat();
  void ResendWeightsToWorkersBehind();
  void ReportTransport();
  int64_t TrainedEnvSteps() const { return learner_.counters().env_steps - learner_.pending_env_steps(); }
  // the stop
  void Drain();
  nlohmann::json Account(WorkerAccount& total, int64_t discarded);

  const common::TaskSpec& task_;
  const LearnerConfig& config_;
  const ServerConfig& sc_;
  const std::function<void()>& on_tick_;
  const std::atomic<bool>* stop_;
  ServerResult res_;
  // the learner, and its group
  Learner learner_;
  const bool grouped_;
  const int rank_;
  const bool writer_;  // rank 0 writes the run's record
  std::unique_ptr<LearnerGroup> group_;
  int64_t env_steps_start_ = 0;
  // the workers' socket, and strangers and broken peers as its monitors saw them
  std::unique_ptr<common::LearnerTransport> transport_;
  common::LearnerTransport::Stats peers_;
  // the run's record (rank 0): metrics.csv and TensorBoard events, appended on resume
  std::unique_ptr<RunRecord> record_;
  // the fleet: ids and accounts, pacing (fleet_pacer.h), and a random id per process start, so
  // workers notice a restarted learner and register again
  WorkerRegistry workers_;
  FleetPacer pacer_;
  const bool pacing_;  // paced runs only (a learner that discards what it receives paces nobody)
  const uint64_t learner_id_;
  int64_t received_episodes_ = 0, received_transitions_ = 0;  // training episodes, for the estimates
  // the weights workers act with
  common::WeightsMessage current_;
  Clock::time_point last_weights_sent_, last_heartbeat_{}, last_tick_;
  int64_t weights_resent_ = 0;  // broadcasts repeated for workers behind
  // what the record and the progress line report
  TrainingEpisodes episodes_;
  EvaluationRounds evaluation_;
  Clock::time_point start_;
  RateWindow rates_;
  int64_t used_ = 0;               // transitions this rank trained on
  int64_t env_steps_trained_ = 0;  // env steps of this rank's own batches
  // the stop: why, this rank's own reason in a group, and whether the learner is draining
  std::string stop_reason_, local_stop_;
  bool draining_ = false;
  common::WorkerMessageDecoded msg_;  // reused: decoding refills its vectors in place
};

LearnerServer::LearnerServer(const common::TaskSpec& task, const LearnerConfig& config, const ServerConfig& sc,
                             const std::function<void()>& on_tick, const std::atomic<bool>* stop)
    : task_(task),
      config_(config),
      sc_(sc),
      on_tick_(on_tick),
      stop_(stop),
      // the linear schedules run over this server's env-steps budget (none: they keep their
      // start values, as in `bench pipeline`)
      learner_(task, [&] {
        LearnerConfig scheduled = config;
        scheduled.schedule_env_steps = sc.env_steps_budget;
        return scheduled;
      }()),
      grouped_(sc.group.enabled()),
      rank_(grouped_ ? sc.group.rank : 0),
      writer_(rank_ == 0),
      workers_(learner_.run_state().next_worker_id),
      pacing_(sc.pace && sc.learning),
      learner_id_(std::random_device{}() * 4294967296ULL + std::random_device{}()),
      evaluation_(sc.eval_every_episodes, 0) {
  fs::create_directories(sc.run_dir);
  learner_.run_state().run_config = sc.run_config;
}

void LearnerServer::FormGroupAndResume() {
  if (grouped_) {
    spdlog::info("learner: rank {} of a group of {} at {}", rank_, sc_.group.size, sc_.group.address);
    group_ = std::make_unique<LearnerGroup>(sc_.group, GroupIdentity(task_, sc_.run_config), sc_.on_group_bound);
  }
  if (sc_.resume && writer_) {
    const std::string path = ResolveCheckpoint(sc_.run_dir);
    learner_.LoadFrom(path);
    spdlog::info("learner: resumed from {} (update {}, {} env steps, version {})", path, learner_.counters().updates,
                 learner_.counters().env_steps, learner_.counters().version);
  }
  if (group_) {
    learner_.JoinGroup(group_.get());
    spdlog::info("learner group: rank {} holds rank 0's state: update {}, {} env steps, weights {:016x}", rank_,
                 learner_.counters().updates, learner_.counters().env_steps, learner_.WeightsChecksum());
  }
  env_steps_start_ = learner_.counters().env_steps;
  evaluation_ = EvaluationRounds(sc_.eval_every_episodes, learner_.counters().episodes);
}

void LearnerServer::Bind() {
  transport_ = std::make_unique<common::LearnerTransport>(sc_.bind, sc_.transport);
  spdlog::info("learner: bound {} (rollouts), +1 weights, +2 requests; run dir {}", transport_->bound_address(),
               sc_.run_dir);
  if (sc_.on_bound) sc_.on_bound(transport_->bound_address());
  if (writer_) record_ = std::make_unique<RunRecord>(sc_.run_dir, sc_.resume);
  MakeWeights();
}

int LearnerServer::Run(ServerResult* result) {
  FormGroupAndResume();
  Bind();
  start_ = last_tick_ = last_weights_sent_ = Clock::now();
  rates_.Add(0.0, learner_.counters().env_steps);
  // a group stops together: a rank that wants to stop says so at the next update, which every
  // rank enters (ready or stopping), and all stop when any said it
  while (true) {
    if (!grouped_) {
      stop_reason_ = BudgetReached();
      if (!stop_reason_.empty()) break;
    } else if (local_stop_.empty()) {
      local_stop_ = BudgetReached();
    }
    ReceiveOne();
    Grant();
    WatchFleet();
    if (!learner_.ReadyToUpdate() && (!grouped_ || local_stop_.empty())) continue;
    if (grouped_ && !GroupAgreesToGoOn()) break;
    UpdateStats st;
    double update_s = 0;
    try {
      st = UpdateAndBroadcast(update_s);
    } catch (const GroupError& e) {
      res_.group_error = e.what();
      stop_reason_ = "lost a rank of the learner group";
      spdlog::error("{}", e.what());
      break;
    }
    Report(st, update_s);
  }
  res_.wall_s = SecondsSince(start_);
  res_.trained_env_steps = TrainedEnvSteps() - env_steps_start_;
  if (result != nullptr) *result = res_;

  // stop: final checkpoint, tell the workers, collect their goodbyes for the accounting
  spdlog::info("learner: stopping ({}) at update {}, {} env steps trained{} ({} received{})", stop_reason_,
               learner_.counters().updates, TrainedEnvSteps(), grouped_ ? " by the group" : "", res_.env_steps,
               grouped_ ? " by this rank" : "");
  // a group's checkpoint holds what the group trained on: every rank's pending batch is dropped
  const int64_t discarded = grouped_ ? learner_.DiscardPending() : 0;
  if (writer_) {
    const fs::path ckpt_dir = fs::path(sc_.run_dir) / "checkpoints";
    spdlog::info("learner: final checkpoint {}", WriteCheckpoint(learner_, ckpt_dir.string(), config_.keep_checkpoints));
  }
  Drain();
  WorkerAccount total;
  const nlohmann::json acc = Account(total, discarded);
  if (writer_) std::ofstream(fs::path(sc_.run_dir) / "accounting.json") << acc.dump(1) << '\n';
  if (result != nullptr) {
    result->created_transitions = total.created;
    result->dropped_stale = total.dropped_stale;
  }
  // every created transition ends as exactly one of these
  spdlog::info("learner: accounting: created {} = used {} + stale {} + invalid {} + incomplete {} + full buffer {} + "
               "unused at the stop {} (sent {}, received {}, accepted {}); env steps: {} trained, {} received",
               total.created, used_, total.dropped_stale, total.dropped_invalid, total.dropped_incomplete,
               total.dropped_buffer, total.unused_at_stop + discarded + learner_.pending_transitions(), total.sent,
               total.received, total.accepted, TrainedEnvSteps() - env_steps_start_, res_.env_steps);
  if (!res_.group_error.empty()) {
    spdlog::error("learner: stopped because the group lost a rank{}; restart the whole group with --resume",
                  writer_ ? " (rank 0 wrote a checkpoint of the last complete update)" : "");
    // a group with a lost peer is left as it is: tearing down its channels and store connection
    // can block on a partitioned peer's sockets, and this process is about to exit
    static_cast<void>(group_.release());
    return 1;
  }
  return 0;
}

std::string LearnerServer::BudgetReached() const {
  // env steps trained on (a group's: the same on every rank after every update); never data
  // received and dropped
  if (sc_.env_steps_budget > 0 && TrainedEnvSteps() >= sc_.env_steps_budget) return "env-steps budget";
  if (sc_.updates_budget > 0 && learner_.counters().updates >= sc_.updates_budget) return "updates budget";
  if (sc_.wall_clock_s > 0 && SecondsSince(start_) >= sc_.wall_clock_s) return "wall-clock budget";
  if (stop_ != nullptr && stop_->load()) return "interrupted";
  return "";
}

void LearnerServer::ReceiveOne() {
  // one request or worker message (or 50 ms of nothing)
  const common::LearnerTransport::Incoming in = transport_->Poll(std::chrono::milliseconds(50));
  if (in.kind == common::LearnerTransport::Kind::kRequest) HandleRequest(in.bytes);
  if (in.kind == common::LearnerTransport::Kind::kWorker) {
    const Clock::time_point r0 = Clock::now();
    HandleWorkerMessage(in.bytes);
    res_.receive_s += SecondsSince(r0);
  }
}

void LearnerServer::WatchFleet() {
  // when the fleet first reached its expected size (bench)
  if (res_.full_fleet_s < 0 && sc_.expected_workers > 0 && workers_.FleetSize() >= sc_.expected_workers) {
    res_.full_fleet_s = SecondsSince(start_);
    res_.trained_at_full_fleet = TrainedEnvSteps() - env_steps_start_;
  }
  // once a second: the heartbeat with every grant, strangers, workers behind
  if (Clock::now() - last_heartbeat_ >= std::chrono::seconds(1)) {
    PublishHeartbeat();
    ReportTransport();
    ResendWeightsToWorkersBehind();
  }
  // every 100 ms: the caller's tick, workers silent too long
  if (Clock::now() - last_tick_ >= std::chrono::milliseconds(100)) {
    last_tick_ = Clock::now();
    if (on_tick_) on_tick_();
    for (const int id : workers_.DeclareSilentGone(Clock::now(), sc_.worker_timeout_s)) {
      spdlog::warn("learner: worker {} silent for {:.0f} s, declared gone (fleet: {} workers)", id,
                   sc_.worker_timeout_s, workers_.FleetSize());
    }
  }
}

bool LearnerServer::GroupAgreesToGoOn() {
  // every rank says whether it wants to stop; all stop when any does
  try {
    std::vector<double> wants(static_cast<size_t>(sc_.group.size), 0.0);
    wants[static_cast<size_t>(rank_)] = local_stop_.empty() ? 0.0 : 1.0;
    wants = group_->SumDoubles(wants);
    std::vector<std::string> who;
    for (size_t r = 0; r < wants.size(); ++r) {
      if (wants[r] > 0) who.push_back(std::to_string(r));
    }
    if (who.empty()) return true;
    stop_reason_ = !local_stop_.empty() ? local_stop_ : "rank " + common::Join(who) + " stopped";
  } catch (const GroupError& e) {
    res_.group_error = e.what();
    stop_reason_ = "lost a rank of the learner group";
    spdlog::error("{}", e.what());
  }
  return false;
}

UpdateStats LearnerServer::UpdateAndBroadcast(double& update_s) {
  // the update
  const Clock::time_point t0 = Clock::now();
  const int64_t local_transitions = learner_.pending_transitions(), local_env_steps = learner_.pending_env_steps();
  const UpdateStats st = learner_.Update();
  update_s = SecondsSince(t0);
  used_ += local_transitions;
  env_steps_trained_ += local_env_steps;
  ++res_.updates;
  res_.allreduce_s += st.allreduce_s;
  res_.policy_lag_sum += st.policy_lag_mean;
  res_.assembly_s += st.assembly_s;
  res_.forward_s += st.forward_s;
  res_.backward_s += st.backward_s;
  res_.optimizer_s += st.optimizer_s;
  // an evaluation round: its weights were trained on what the learner has taken in so far
  if (writer_) evaluation_.MaybeStart(learner_.counters().episodes, TrainedEnvSteps());
  // the new weights to every worker, and grants for the next batch
  MakeWeights();
  PublishWeights();
  Grant();
  evaluation_.Settle();
  return st;
}

void LearnerServer::Report(const UpdateStats& st, double update_s) {
  res_.update_s += update_s;
  // the progress line: rates and the ETA count env steps trained on
  const double t = SecondsSince(start_);
  rates_.Add(t, TrainedEnvSteps());
  Progress p;
  p.stats = st;
  p.env_steps_trained = TrainedEnvSteps();
  p.rate_10s = rates_.Rate(t, 10.0);
  p.rate_60s = rates_.Rate(t, 60.0);
  p.episodes = learner_.counters().episodes;
  p.train_return = episodes_.MeanReturn();
  p.eval_return = evaluation_.last_return();
  p.cost = episodes_.MeanCost();
  p.macro_actions = episodes_.MeanMacroActions();
  p.constrained = config_.ppo.constrained();
  p.fleet = workers_.FleetSize();
  p.eta_s = sc_.env_steps_budget > 0 && p.rate_60s > 0
                ? static_cast<double>(sc_.env_steps_budget - TrainedEnvSteps()) / p.rate_60s
                : std::nan("");
  spdlog::info("{}", ProgressLine(p));
  if (grouped_) {
    spdlog::info("learner group: rank {} update {} weights {:016x} (all-reduce {:.3f} s of {:.3f} s)", rank_, st.update,
                 learner_.WeightsChecksum(), st.allreduce_s, update_s);
  }
  if (!writer_) {  // rank 0 writes the record
    episodes_.Clear();
    return;
  }
  // the metrics row, and a checkpoint every checkpoint_every updates
  UpdateRow row;
  row.stats = st;
  row.env_steps = learner_.counters().env_steps;
  row.episodes = learner_.counters().episodes;
  row.transitions = learner_.counters().transitions;
  row.dropped_stale = learner_.counters().dropped_stale;
  episodes_.Fill(row);
  evaluation_.Fill(row);
  row.env_steps_per_second = p.rate_10s;
  row.update_s = update_s;
  row.wall_s = t;
  row.constrained = config_.ppo.constrained();
  record_->Write(row);
  episodes_.Clear();
  if (learner_.counters().updates % config_.checkpoint_every == 0) {
    WriteCheckpoint(learner_, (fs::path(sc_.run_dir) / "checkpoints").string(), config_.keep_checkpoints);
  }
}

void LearnerServer::HandleRequest(const std::string& bytes) {
  common::RequestDecoded req;
  if (const std::string e = common::DecodeRequest(bytes, req); !e.empty()) {
    common::ConfigReplyMessage r;
    r.reason = "bad request: " + e;
    transport_->Reply(common::EncodeConfigReply(r));
    return;
  }
  if (req.config) {
    transport_->Reply(common::EncodeConfigReply(ReplyToConfigRequest(*req.config)));
  } else {
    transport_->Reply(common::EncodeHelloReply(ReplyToHello(*req.hello)));
  }
}

common::ConfigReplyMessage LearnerServer::ReplyToConfigRequest(const common::ConfigRequestMessage& req) {
  // a worker of the same build gets an id, the run's settings, its seeds and whether it is paced
  common::ConfigReplyMessage r;
  if (req.build_version != common::BuildVersion()) {
    r.reason = "this worker's build (" + req.build_version + ") is not the learner's (" + common::BuildVersion() +
               "): run the same build on both sides";
    return r;
  }
  r.accepted = true;
  r.worker_id = workers_.AssignId(req.requested_worker_id, req.registered_with == learner_id_);
  r.run_config = sc_.worker_config;
  r.num_envs = sc_.num_envs_per_worker;
  r.base_seed = sc_.base_seed + static_cast<uint64_t>(rank_) * kRankSeedStride;
  r.learner_id = learner_id_;
  r.paced = pacing_;
  return r;
}

common::HelloReplyMessage LearnerServer::ReplyToHello(const common::HelloMessage& hello) {
  // a worker whose envs match the task registers: the weights, its registration and its grant
  common::HelloReplyMessage r;
  const std::string diff = common::DiffTaskSpecs(hello.spec, task_);
  if (!diff.empty()) {
    r.reason = "spec does not match the learner's: " + diff;
    spdlog::warn("learner: rejected worker {}: {}", hello.worker_id, r.reason);
    return r;
  }
  r.accepted = true;
  WorkerAccount& a = workers_.Register(hello.worker_id, Clock::now());
  MakeWeights();
  r.weights = current_;
  r.registration = pacer_.Register(hello.worker_id, a.last_seen);
  Grant();
  r.granted_env_steps = pacer_.granted(hello.worker_id);
  spdlog::info("learner: worker {} joined (fleet: {} workers)", hello.worker_id, workers_.FleetSize());
  return r;
}

void LearnerServer::HandleWorkerMessage(const std::string& bytes) {
  // a message that does not decode, or from an unregistered worker, is counted under worker -1
  if (const std::string e = common::DecodeWorkerMessage(bytes, &task_, msg_); !e.empty()) {
    workers_.CountInvalidMessage();
    spdlog::warn("learner: rejected a worker message: {}", e);
    return;
  }
  const int id = msg_.rollout ? msg_.rollout->worker_id : msg_.heartbeat ? msg_.heartbeat->worker_id : msg_.goodbye->worker_id;
  WorkerAccount* found = workers_.Find(id);
  if (found == nullptr) {
    workers_.CountInvalidMessage();
    spdlog::warn("learner: message from unregistered worker {}", id);
    return;
  }
  // the worker is alive (and back, if it was declared gone)
  WorkerAccount& a = *found;
  a.last_seen = Clock::now();
  pacer_.Seen(id, a.last_seen);
  if (a.gone && !msg_.goodbye) {
    a.gone = false;
    spdlog::info("learner: worker {} is back (fleet: {} workers)", id, workers_.FleetSize());
  }
  // its counts (a heartbeat, a goodbye), or its episodes
  if (msg_.heartbeat) {
    const common::HeartbeatMessage& h = *msg_.heartbeat;
    a.reported_version = h.policy_version;
    a.reported_at = a.last_seen;
    a.sent = std::max(a.sent, h.sent_transitions_total);
    a.created_inc = std::max(a.created_inc, h.created_transitions_total);
    a.buffer_inc = std::max(a.buffer_inc, h.dropped_buffer);
    return;
  }
  if (msg_.goodbye) {
    const common::GoodbyeMessage& g = *msg_.goodbye;
    a.sent = std::max(a.sent, g.sent_transitions_total);
    a.said_goodbye = true;
    a.versions_received = g.versions_received;
    a.last_version = g.last_version;
    a.first_version = g.first_version;
    a.buffer_inc = std::max(a.buffer_inc, g.dropped_buffer);
    a.created_inc = std::max(a.created_inc, g.created_transitions_total);
    a.unfinished_inc = g.unfinished_transitions;
    a.gone = false;
    pacer_.Leave(id);
    if (!draining_) spdlog::info("learner: worker {} left (fleet: {} workers)", id, workers_.FleetSize());
    return;
  }
  TakeRollout(id, a, *msg_.rollout);
}

void LearnerServer::TakeRollout(int id, WorkerAccount& a, const common::RolloutMessage& rollout) {
  a.sent = std::max(a.sent, rollout.sent_transitions_total);
  for (const common::EpisodeRecord& ep : rollout.episodes) {
    const common::EpisodeSummary& s = ep.stats;
    if (s.evaluation) {
      evaluation_.Add(s);
      continue;
    }
    // a training episode: counted, then trained on unless the learner is stopping or only
    // measures (bench pipeline)
    const int64_t n = static_cast<int64_t>(ep.transitions.size());
    a.received += n;
    a.received_inc += n;
    if (draining_) {
      a.unused_at_stop += n;
      continue;
    }
    if (res_.first_data_s < 0) res_.first_data_s = SecondsSince(start_);
    res_.env_steps += s.length;
    ++received_episodes_;
    received_transitions_ += n;
    pacer_.Received(id, s.length);
    if (!sc_.learning) {
      a.unused_at_stop += n;
      continue;
    }
    const int64_t stale_before = learner_.counters().dropped_stale;
    try {
      a.accepted += learner_.AddEpisode(ep.transitions, s.length);
      a.dropped_stale += learner_.counters().dropped_stale - stale_before;
    } catch (const std::invalid_argument& err) {
      a.dropped_invalid += n;
      spdlog::warn("learner: worker {} episode rejected: {}", id, err.what());
      continue;
    }
    episodes_.Add(s);
  }
}

int64_t LearnerServer::WaveEnvSteps() const {
  // a worker's envs finish their episodes together: num_envs x the episode length (the mean so
  // far; before any arrived, max_cycles when the run sets it, else MPE's default of 25)
  int64_t length = 25;
  if (received_episodes_ > 0) {
    length = std::max<int64_t>(1, res_.env_steps / received_episodes_);
  } else if (const auto it = sc_.worker_config.find("max_cycles"); it != sc_.worker_config.end()) {
    length = std::max<int64_t>(1, std::atoll(it->second.c_str()));
  }
  return static_cast<int64_t>(sc_.num_envs_per_worker) * length;
}

int64_t LearnerServer::PaceTarget() const {
  // the env steps the batch being filled needs, plus pace_ahead batches (a batch in transitions
  // is converted at the env steps per transition seen so far)
  double batch = static_cast<double>(learner_.CurrentBatchSize());
  if (config_.batch_unit != BatchUnit::kEnvSteps) {
    batch *= received_transitions_ > 0 ? static_cast<double>(res_.env_steps) / static_cast<double>(received_transitions_)
                                       : 1.0;
  }
  return static_cast<int64_t>(std::ceil(batch * (1.0 + sc_.pace_ahead)));
}

void LearnerServer::Grant() {
  if (pacing_ && !draining_ &&
      pacer_.Grant(learner_.pending_env_steps(), PaceTarget(), WaveEnvSteps(), Clock::now())) {
    PublishHeartbeat();
  }
}

void LearnerServer::MakeWeights() {
  // the evaluation round's episodes are split over the fleet
  current_.version = learner_.counters().version;
  current_.actor_blob = learner_.ExportWeights().Serialize();
  current_.eval_round = evaluation_.round();
  const int n = std::max({1, sc_.expected_workers, workers_.FleetSize()});
  current_.eval_episodes = static_cast<uint32_t>(std::max(1, (sc_.eval_episodes + n - 1) / n));
}

void LearnerServer::PublishWeights() {
  transport_->Publish("w", common::EncodeWeightsBroadcast(current_));
  last_weights_sent_ = Clock::now();
}

void LearnerServer::PublishHeartbeat() {
  // the heartbeat carries every worker's grant: sent once a second, and at once when one grew
  transport_->Publish("h",
                      common::EncodeLearnerHeartbeat({learner_id_, learner_.counters().version, pacer_.Grants()}));
  last_heartbeat_ = Clock::now();
}

void LearnerServer::ResendWeightsToWorkersBehind() {
  // A worker that missed a weights broadcast (a partition, a slow subscriber) acts with old
  // weights until the next update; when all it sends is too stale to train on and no other
  // worker feeds the learner, that update never comes. So a worker that, a second after the last
  // broadcast, still reports an older version gets the current weights again.
  bool resend = false;
  for (auto& [id, a] : workers_.accounts()) {
    const bool behind = id >= 0 && !a.gone && !a.said_goodbye && a.reported_version >= 0 &&
                        a.reported_version < current_.version &&
                        a.reported_at - last_weights_sent_ > std::chrono::seconds(1);
    if (behind && !a.behind) {
      spdlog::warn("learner: worker {} still acts with weights version {} (current {}); sending them again", id,
                   a.reported_version, current_.version);
    }
    a.behind = behind;
    resend = resend || behind;
  }
  if (resend) {
    PublishWeights();
    ++weights_resent_;
  }
}

void LearnerServer::ReportTransport() {
  const common::LearnerTransport::Stats s = transport_->stats();
  if (s.auth_denied > peers_.auth_denied) {
    spdlog::warn("learner: refused {} CURVE handshake(s): key not on the allow-list ({} in all)",
                 s.auth_denied - peers_.auth_denied, s.auth_denied);
  }
  if (s.handshake_failed > peers_.handshake_failed) {
    spdlog::warn("learner: {} peer(s) failed the handshake (not CURVE, wrong learner key, or not ZeroMQ; {} in all)",
                 s.handshake_failed - peers_.handshake_failed, s.handshake_failed);
  }
  peers_ = s;
}

void LearnerServer::Drain() {
  // the stop broadcast every 200 ms until every worker said goodbye or drain_s passed; what
  // still arrives is counted, not trained on
  draining_ = true;
  const Clock::time_point until =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(sc_.drain_s));
  Clock::time_point last_stop{};
  while (Clock::now() < until) {
    if (Clock::now() - last_stop > std::chrono::milliseconds(200)) {
      transport_->Publish("s", common::EncodeStopBroadcast(stop_reason_));
      last_stop = Clock::now();
    }
    if (workers_.AllDone()) break;
    ReceiveOne();
  }
}

nlohmann::json LearnerServer::Account(WorkerAccount& total, int64_t discarded) {
  // per worker and total, with what the learner did with what arrived
  nlohmann::json acc = workers_.SettleAndAccount(&total);
  acc["total"]["used"] = used_;
  acc["total"]["pending_unused"] = discarded + learner_.pending_transitions();
  ReportTransport();
  acc["transport"] = {{"connections", peers_.connections}, {"auth_denied", peers_.auth_denied},
                      {"handshake_failed", peers_.handshake_failed}, {"disconnects", peers_.disconnects},
                      {"weights_resent", weights_resent_}};
  acc["env_steps"] = learner_.counters().env_steps;
  acc["updates"] = learner_.counters().updates;
  acc["version"] = learner_.counters().version;
  // what this rank's own batches held since the start (a group's ranks sum to the group's), and
  // the env steps of every training episode that arrived (used, stale or unused)
  acc["env_steps_trained"] = env_steps_trained_;
  acc["env_steps_received"] = res_.env_steps;
  if (!grouped_) return acc;
  // a group: rank 0's record gathers every rank's
  acc["env_steps_start"] = env_steps_start_;
  acc["rank"] = rank_;
  if (!res_.group_error.empty()) acc["group_error"] = res_.group_error;
  const std::vector<std::string> all = res_.group_error.empty()
                                           ? group_->GatherStrings("accounting", acc.dump(), sc_.group.timeout_s)
                                           : std::vector<std::string>{acc.dump()};
  return writer_ ? GroupAccounting(all, learner_, sc_, env_steps_start_, res_.group_error) : acc;
}

}  // namespace

int RunLearnerServer(const common::TaskSpec& task, const LearnerConfig& config, const ServerConfig& sc,
                     const std::function<void()>& on_tick, const std::atomic<bool>* stop, ServerResult* result) {
  LearnerServer server(task, config, sc, on_tick, stop);
  return server.Run(result);
}

}  // namespace macmappo::learner
