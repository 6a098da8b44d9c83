// A data-parallel learner group: W learner processes (ranks) that train one policy together.
// Rank 0 serves the rendezvous store (c10d's TCPStore) at the group address; every rank then
// opens collective channels, each a c10d ProcessGroupGloo of its own, so that the networks'
// gradient all-reduces can run side by side on the update's threads (collectives of one channel
// run in one order on every rank; the learner gives each update thread its own channel).
//
// Faults: every collective is bounded by the group timeout. A rank that dies makes the peers'
// collectives fail at once (its sockets close) or within the timeout (a partition); the error
// (GroupError) names the lost rank, told by the ranks' heartbeats in the store: a rank whose
// heartbeat stopped is lost, and when the store itself is gone, rank 0 is.
#pragma once

#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "common/kv.h"
#include "learner/group_config.h"

namespace c10d {
class ProcessGroupGloo;
class Store;
}  // namespace c10d

namespace macmappo::learner {

// A collective or the rendezvous did not complete: a rank is lost (-1: not known).
class GroupError : public std::runtime_error {
 public:
  GroupError(const std::string& what, int lost_rank) : std::runtime_error(what), lost_rank_(lost_rank) {}
  int lost_rank() const { return lost_rank_; }

 private:
  int lost_rank_;
};

class LearnerGroup {
 public:
  // Joins the group (blocks until every rank arrived, at most the timeout). Every rank hands in
  // `identity`, what must agree across the group (build, task, training config); rank 0 compares
  // each with its own and refuses a rank that differs: std::invalid_argument naming the rank and
  // every differing key, thrown on that rank and on rank 0. GroupError when a rank does not
  // arrive in time.
  // `on_bound` (rank 0, may be empty) gets address() once the store is bound, before the wait.
  LearnerGroup(const GroupConfig& config, const common::KeyValues& identity,
               const std::function<void(const std::string&)>& on_bound = {});
  ~LearnerGroup();
  LearnerGroup(const LearnerGroup&) = delete;
  LearnerGroup& operator=(const LearnerGroup&) = delete;

  int rank() const { return config_.rank; }
  int size() const { return config_.size; }
  // The group address with the port rank 0 bound (what the other ranks are given).
  const std::string& address() const { return address_; }

  // Opens channels 0..n-1 (each rank with the same n, in the same order); channel 0 is the
  // control channel. Existing channels are kept.
  void OpenChannels(int n);
  int channels() const { return static_cast<int>(channels_.size()); }

  // In-place sum over the ranks of a contiguous float or double tensor (one collective); every
  // rank receives the same bits. Throws GroupError.
  void AllReduceSum(torch::Tensor& t, int channel);
  // Sets `t` on every rank to rank 0's `t`. Throws GroupError.
  void Broadcast(torch::Tensor& t, int channel);
  // The element-wise sum over ranks of `v` (channel 0).
  std::vector<double> SumDoubles(const std::vector<double>& v);
  // Rank 0: every rank's `mine` (its own at [0]), through the store, waiting at most `timeout_s`
  // for each; other ranks: hand in `mine` and return {mine}. Ranks that did not answer give "".
  std::vector<std::string> GatherStrings(const std::string& tag, const std::string& mine, double timeout_s);

 private:
  void JoinAsRank(const common::KeyValues& identity);  // ranks 1..W-1
  void AdmitRanks(const common::KeyValues& identity);  // rank 0
  void RefuseLaterAttempts(const std::string& rank, int admitted);  // rank 0
  bool AwaitKey(const std::string& key, std::chrono::milliseconds timeout);  // rank 0
  void SayGoodbye();     // ranks 1..W-1: this rank lets go of the store
  void AwaitGoodbyes();  // rank 0, before it closes the store
  [[noreturn]] void Fail(const std::string& what, const std::exception& e);
  // ranks whose heartbeat stopped (one when the store is gone: rank 0)
  std::vector<int> LostRanks();
  void Heartbeat();

  GroupConfig config_;
  std::string host_;
  int port_ = 0;
  std::string address_;
  std::string local_ip_;  // this rank's address on the route to rank 0 (Gloo's device)
  c10::intrusive_ptr<c10d::Store> store_;
  std::vector<c10::intrusive_ptr<c10d::ProcessGroupGloo>> channels_;
  // heartbeats: a thread with a store connection of its own, which LostRanks reads too
  c10::intrusive_ptr<c10d::Store> beat_store_;
  std::thread heartbeat_;
  std::mutex hb_mu_;
  std::condition_variable hb_cv_;
  bool hb_stop_ = false;
  std::mutex fail_mu_;
  std::string failure_;  // the first diagnosis (collectives failing on several threads report it once)
  int failure_rank_ = -1;
};

}  // namespace macmappo::learner
