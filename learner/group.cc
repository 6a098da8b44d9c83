#include "learner/group.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>

#include "learner/group_auth.h"

namespace macmappo::learner {
namespace {

using Ms = std::chrono::milliseconds;
constexpr auto kHeartbeatPeriod = Ms(500);
// a live rank beats every kHeartbeatPeriod: five periods without one is a lost rank
constexpr auto kLostAfter = kHeartbeatPeriod * 5;
constexpr auto kGoodbyePoll = Ms(20);

std::string BeatKey(int rank) { return "hb/" + std::to_string(rank); }

std::string JoinedTwice(const std::string& rank) {
  return "learner group: rank " + rank + " joined twice (give every process its own --rank)";
}

Ms ToMs(double s) { return Ms(static_cast<int64_t>(s * 1000.0)); }

// The first line of an exception's message (c10::Error carries a backtrace after it).
std::string Brief(const std::exception& e) {
  const auto* c = dynamic_cast<const c10::Error*>(&e);
  std::string s = c != nullptr ? c->what_without_backtrace() : e.what();
  if (const size_t nl = s.find('\n'); nl != std::string::npos) s.resize(nl);
  return s;
}

std::vector<uint8_t> Bytes(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }
std::string String(const std::vector<uint8_t>& b) { return std::string(b.begin(), b.end()); }

// This machine's address on the route to host:port (the interface Gloo listens on for its peers).
std::string LocalAddressTowards(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  if (getaddrinfo(host.c_str(), std::to_string(port == 0 ? 9 : port).c_str(), &hints, &res) != 0 || res == nullptr) {
    throw std::invalid_argument("--group: cannot resolve host '" + host + "'");
  }
  std::string out = "127.0.0.1";
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd >= 0) {
    if (connect(fd, res->ai_addr, res->ai_addrlen) == 0) {  // UDP: no packet, only the route
      sockaddr_in local{};
      socklen_t len = sizeof(local);
      char buf[INET_ADDRSTRLEN];
      if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len) == 0 &&
          inet_ntop(AF_INET, &local.sin_addr, buf, sizeof(buf)) != nullptr) {
        out = buf;
      }
    }
    close(fd);
  }
  freeaddrinfo(res);
  return out;
}

c10::intrusive_ptr<c10d::TCPStore> Connect(const std::string& host, int port, Ms timeout) {
  c10d::TCPStoreOptions o;
  o.port = static_cast<uint16_t>(port);
  o.isServer = false;
  o.waitWorkers = false;
  o.timeout = timeout;
  return c10::make_intrusive<c10d::TCPStore>(host, o);
}

// How c10d's TCPStore (libtorch 1.13) constrains this file:
// - a client's wait(keys, timeout) leaves that timeout on its socket for every later call, and one
//   that timed out leaves its answer in flight, so the connection is out of step from then on: a
//   bounded wait that may time out runs on a connection of its own (AwaitKey), which is dropped;
// - every client has a thread that watches its connection and ends the process (std::terminate)
//   when the server resets it, which closing the server under a connection it has not yet
//   accepted does: so rank 0 closes its store only once every other rank has let go of it
//   (AwaitGoodbyes), and a rank's connections are made, and proven by a round trip, while the
//   group forms, never in the middle of a failure.

}  // namespace

LearnerGroup::LearnerGroup(const GroupConfig& config, const common::KeyValues& identity,
                           const std::function<void(const std::string&)>& on_bound)
    : config_(config) {
  ValidateGroupConfig(config_);
  std::tie(host_, port_) = ParseGroupAddress(config_.address);
  local_ip_ = LocalAddressTowards(host_, port_);
  const Ms timeout = ToMs(config_.timeout_s);
  try {
    if (config_.rank == 0) {
      c10d::TCPStoreOptions o;
      o.port = static_cast<uint16_t>(port_);
      o.isServer = true;
      o.waitWorkers = false;
      o.timeout = timeout;
      auto s = c10::make_intrusive<c10d::TCPStore>(host_, o);
      port_ = s->getPort();
      store_ = s;
    } else {
      store_ = Connect(host_, port_, timeout);
    }
  } catch (const std::exception& e) {
    throw GroupError(config_.rank == 0 ? "learner group: rank 0 cannot serve the group's store on " + config_.address +
                                             ": " + Brief(e)
                                       : "learner group: cannot reach rank 0's store at " + config_.address +
                                             " within " + std::to_string(static_cast<int>(config_.timeout_s)) +
                                             " s: " + Brief(e),
                     0);
  }
  address_ = "tcp://" + (host_.find(':') != std::string::npos ? "[" + host_ + "]" : host_) + ":" + std::to_string(port_);
  if (config_.rank == 0) {
    // the nonce every join proves the secret over (set before anyone is told the address)
    store_->set("auth/nonce", Bytes(RandomHex(32)));
    spdlog::info("learner group: rank 0 serves the group's store at {}; waiting for {} more rank(s){}", address_,
                 config_.size - 1, config_.secret.empty() ? "" : " that prove the group secret");
    if (on_bound) on_bound(address_);
  }
  try {
    if (config_.rank == 0) {
      AdmitRanks(identity);
    } else {
      JoinAsRank(identity);
    }
    // the heartbeat's connection, proven by a round trip (the store has accepted it before the
    // group is formed; see the note on TCPStore above), whose calls then wait at most the timeout
    beat_store_ = Connect(config_.rank == 0 ? "127.0.0.1" : host_, port_, timeout);
    beat_store_->add(BeatKey(config_.rank), 0);
    beat_store_->wait({BeatKey(config_.rank)}, timeout);
  } catch (const std::invalid_argument&) {
    throw;
  } catch (const GroupError&) {
    throw;
  } catch (const std::exception& e) {
    throw GroupError("learner group: joining failed: " + Brief(e), config_.rank == 0 ? -1 : 0);
  }
  heartbeat_ = std::thread([this] { Heartbeat(); });
  spdlog::info("learner group: rank {} of {} joined at {} (collectives on {}, timeout {:.0f} s)", config_.rank,
               config_.size, address_, local_ip_, config_.timeout_s);
}

// Joining, rank r's side. Each try is an attempt n of its own (a refused attempt, say one without
// the secret, leaves the slot to the next): the rank hands in a challenge, its proof of the
// secret over rank 0's nonce, r, n and the challenge, and its identity; rank 0's verdict says ok
// (with its proof over the same) or why not. An attempt made after another process was admitted
// as this rank finds "admitted/r"; rank 0 refuses the ones made before (AdmitRanks).
void LearnerGroup::JoinAsRank(const common::KeyValues& identity) {
  const std::string me = std::to_string(config_.rank);
  const Ms timeout = ToMs(config_.timeout_s);
  const std::string n = std::to_string(store_->add("attempt/" + me, 1));
  if (store_->check({"admitted/" + me})) throw std::invalid_argument(JoinedTwice(me));
  store_->wait({"auth/nonce"}, timeout);
  const std::string nonce = String(store_->get("auth/nonce"));
  const std::string challenge = RandomHex(16);
  const std::string message = nonce + "|" + me + "|" + n + "|" + challenge;
  nlohmann::json hello = {{"challenge", challenge}, {"identity", identity}};
  if (!config_.secret.empty()) hello["proof"] = GroupProof(config_.secret, "join|" + message);
  store_->set("hello/" + me + "/" + n, Bytes(hello.dump()));
  const std::string verdict_key = "verdict/" + me + "/" + n;
  try {
    store_->wait({verdict_key}, timeout);
  } catch (const std::exception&) {
    throw GroupError("learner group: rank 0 did not answer rank " + me + "'s join within " +
                         std::to_string(static_cast<int>(config_.timeout_s)) + " s (--group-timeout)",
                     0);
  }
  const nlohmann::json verdict = nlohmann::json::parse(String(store_->get(verdict_key)));
  if (!verdict.at("ok").get<bool>()) {
    // rank 0 waits for this before it exits; once it has it, it may close the store at any moment,
    // so nothing more is asked of the store, and a store already gone does not hide the verdict
    try {
      store_->set("read/" + me + "/" + n, Bytes("1"));
    } catch (const std::exception&) {
    }
    throw std::invalid_argument(verdict.at("reason").get<std::string>());
  }
  if (!config_.secret.empty() &&
      !SameProof(verdict.value("proof", std::string()), GroupProof(config_.secret, "admit|" + message))) {
    SayGoodbye();  // rank 0 counts this rank in: it lets go of the store at once
    throw std::invalid_argument("learner group: rank 0 at " + address_ +
                                " did not prove the group secret (it has none, or another): rank " + me + " does not join");
  }
}

// Joining, rank 0's side: for every rank, its attempts in order until one proves the secret (when
// the group has one; the others are refused, logged, and the group waits on) and then has rank 0's
// identity, or is refused naming every key that differs (then rank 0 stops too, once each refused
// rank read its verdict).
void LearnerGroup::AdmitRanks(const common::KeyValues& identity) {
  const Ms timeout = ToMs(config_.timeout_s);
  const std::string nonce = String(store_->get("auth/nonce"));
  std::string refused;
  std::vector<std::string> refused_reads;
  for (int r = 1; r < config_.size; ++r) {
    const std::string rs = std::to_string(r);
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (int attempt = 1;; ++attempt) {
      const std::string n = std::to_string(attempt);
      const auto left = std::chrono::duration_cast<Ms>(deadline - std::chrono::steady_clock::now());
      const std::string hello_key = "hello/" + rs + "/" + n;
      if (!AwaitKey(hello_key, std::max(Ms(1), left))) {
        throw GroupError("learner group: rank " + rs + " did not join within " +
                             std::to_string(static_cast<int>(config_.timeout_s)) + " s (--group-timeout)",
                         r);
      }
      nlohmann::json hello;
      std::string why;
      try {
        hello = nlohmann::json::parse(String(store_->get(hello_key)));
        hello.at("challenge").get<std::string>();
        hello.at("identity").get<common::KeyValues>();
      } catch (const std::exception&) {
        why = "its join request is malformed";
      }
      const std::string message = nonce + "|" + rs + "|" + n + "|" + hello.value("challenge", std::string());
      if (why.empty() && !config_.secret.empty() &&
          !SameProof(hello.value("proof", std::string()), GroupProof(config_.secret, "join|" + message))) {
        why = hello.contains("proof") ? "its group secret is not this group's" : "it has no group secret (--group-secret)";
      }
      if (!why.empty()) {
        spdlog::warn("learner group: refused a process joining as rank {}: {}; still waiting for rank {}", r, why, r);
        store_->set("verdict/" + rs + "/" + n,
                    Bytes(nlohmann::json({{"ok", false}, {"reason", "learner group: rank " + rs + " refused: " + why}}).dump()));
        continue;
      }
      const common::KeyValues theirs = hello.at("identity").get<common::KeyValues>();
      std::vector<std::string> diff;
      common::KeyValues all = identity;
      all.insert(theirs.begin(), theirs.end());
      for (const auto& [k, unused] : all) {
        const auto a = identity.find(k), b = theirs.find(k);
        const std::string va = a == identity.end() ? "(unset)" : a->second;
        const std::string vb = b == theirs.end() ? "(unset)" : b->second;
        if (va != vb) diff.push_back(k + ": rank " + rs + " has '" + vb + "', rank 0 has '" + va + "'");
      }
      nlohmann::json verdict = {{"ok", diff.empty()}};
      if (!diff.empty()) {
        verdict["reason"] = "learner group: rank " + rs + " refused, it differs from rank 0 in " + common::Join(diff);
        if (refused.empty()) refused = verdict["reason"].get<std::string>();
        refused_reads.push_back("read/" + rs + "/" + n);
      } else if (!config_.secret.empty()) {
        verdict["proof"] = GroupProof(config_.secret, "admit|" + message);
      }
      store_->set("verdict/" + rs + "/" + n, Bytes(verdict.dump()));
      store_->set("admitted/" + rs, Bytes(n));
      RefuseLaterAttempts(rs, attempt);
      break;
    }
  }
  if (!refused.empty()) {
    // the store lives in this process: let every refused rank read its verdict (bounded) before
    // this one exits and takes the store with it
    for (const std::string& key : refused_reads) AwaitKey(key, std::min(timeout, Ms(10000)));
    throw std::invalid_argument(refused);
  }
}

// Attempts at rank r made before attempt `admitted` was admitted and after it: each is told that
// another process holds the rank (the later ones find "admitted/r" themselves).
void LearnerGroup::RefuseLaterAttempts(const std::string& rs, int admitted) {
  const int64_t attempts = store_->add("attempt/" + rs, 0);
  const std::string reason = nlohmann::json({{"ok", false}, {"reason", JoinedTwice(rs)}}).dump();
  for (int64_t later = admitted + 1; later <= attempts; ++later) {
    store_->set("verdict/" + rs + "/" + std::to_string(later), Bytes(reason));
  }
}

// Rank 0: waits at most `timeout` for `key` on a connection of its own to its own store (see the
// note on TCPStore above); true when the key is there.
bool LearnerGroup::AwaitKey(const std::string& key, Ms timeout) {
  try {
    if (store_->check({key})) return true;
    Connect("127.0.0.1", port_, Ms(5000))->wait({key}, timeout);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

// Teardown in the order the store needs (see the note on TCPStore above): the heartbeat and the
// channels stop, then a rank other than 0 says goodbye and lets go of the store, while rank 0
// keeps it until every other rank has.
LearnerGroup::~LearnerGroup() {
  {
    std::lock_guard<std::mutex> lock(hb_mu_);
    hb_stop_ = true;
  }
  hb_cv_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  channels_.clear();
  if (config_.rank == 0) {
    AwaitGoodbyes();
  } else {
    SayGoodbye();
  }
  beat_store_.reset();
  store_.reset();
}

void LearnerGroup::SayGoodbye() {
  try {
    store_->set("bye/" + std::to_string(config_.rank), Bytes("1"));
  } catch (const std::exception&) {
    // the store is gone already: there is no one to tell
  }
}

// Rank 0 waits for each other rank's goodbye while that rank still beats (a rank that died says
// none), and at most the group timeout in all.
void LearnerGroup::AwaitGoodbyes() {
  const auto deadline = std::chrono::steady_clock::now() + ToMs(config_.timeout_s);
  try {
    for (int r = 1; r < config_.size; ++r) {
      const std::string bye = "bye/" + std::to_string(r);
      int64_t beats = store_->add(BeatKey(r), 0);
      auto last_beat = std::chrono::steady_clock::now();
      while (!store_->check({bye})) {
        const auto now = std::chrono::steady_clock::now();
        if (now >= deadline || now - last_beat > kLostAfter) break;
        if (const int64_t b = store_->add(BeatKey(r), 0); b != beats) {
          beats = b;
          last_beat = now;
        }
        std::this_thread::sleep_for(kGoodbyePoll);
      }
    }
  } catch (const std::exception& e) {
    spdlog::warn("learner group: rank 0 closes the group's store without every goodbye: {}", Brief(e));
  }
}

void LearnerGroup::Heartbeat() {
  const std::string key = BeatKey(config_.rank);
  std::unique_lock<std::mutex> lock(hb_mu_);
  while (!hb_stop_) {
    lock.unlock();
    try {
      beat_store_->add(key, 1);
    } catch (const std::exception&) {
      return;  // the store is gone: the main thread's next collective finds out
    }
    lock.lock();
    hb_cv_.wait_for(lock, kHeartbeatPeriod, [this] { return hb_stop_; });
  }
}

std::vector<int> LearnerGroup::LostRanks() {
  std::vector<int> lost;
  try {
    std::vector<int64_t> before(config_.size);
    for (int r = 0; r < config_.size; ++r) before[r] = beat_store_->add(BeatKey(r), 0);
    std::this_thread::sleep_for(kLostAfter);
    for (int r = 0; r < config_.size; ++r) {
      if (r != config_.rank && beat_store_->add(BeatKey(r), 0) == before[r]) lost.push_back(r);
    }
  } catch (const std::exception&) {
    if (config_.rank != 0) lost.push_back(0);  // the store lives in rank 0
  }
  return lost;
}

void LearnerGroup::Fail(const std::string& what, const std::exception& e) {
  std::lock_guard<std::mutex> lock(fail_mu_);
  if (failure_.empty()) {
    const std::vector<int> lost = LostRanks();
    std::vector<std::string> names;
    for (int r : lost) names.push_back(std::to_string(r));
    if (lost.empty()) {
      failure_ = "learner group: " + what + " on rank " + std::to_string(config_.rank) + " failed (" + Brief(e) +
                 ") though every rank still beats: a rank waited longer than --group-timeout (" +
                 std::to_string(static_cast<int>(config_.timeout_s)) +
                 " s) for its workers' data, or the network drops the collectives";
    } else {
      failure_ = "learner group: lost rank " + common::Join(names) +
                 (lost.size() == 1 && lost[0] == 0 && config_.rank != 0 ? " (the group's store is gone)"
                                                                          : " (its heartbeat stopped)") +
                 "; " + what + " on rank " + std::to_string(config_.rank) + " failed: " + Brief(e);
      failure_rank_ = lost.front();
    }
  }
  throw GroupError(failure_, failure_rank_);
}

void LearnerGroup::OpenChannels(int n) {
  const Ms timeout = ToMs(config_.timeout_s);
  while (static_cast<int>(channels_.size()) < n) {
    const int c = static_cast<int>(channels_.size());
    auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
    opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(local_ip_));
    opts->threads = 1;
    try {
      channels_.push_back(c10::make_intrusive<c10d::ProcessGroupGloo>(
          c10::make_intrusive<c10d::PrefixStore>("ch" + std::to_string(c), store_), config_.rank, config_.size, opts));
    } catch (const std::exception& e) {
      Fail("opening collective channel " + std::to_string(c), e);
    }
  }
}

void LearnerGroup::AllReduceSum(torch::Tensor& t, int channel) {
  std::vector<at::Tensor> v{t};
  try {
    channels_.at(static_cast<size_t>(channel))->allreduce(v)->wait();
  } catch (const std::exception& e) {
    Fail("all-reduce", e);
  }
}

void LearnerGroup::Broadcast(torch::Tensor& t, int channel) {
  std::vector<at::Tensor> v{t};
  c10d::BroadcastOptions o;
  o.rootRank = 0;
  try {
    channels_.at(static_cast<size_t>(channel))->broadcast(v, o)->wait();
  } catch (const std::exception& e) {
    Fail("broadcast", e);
  }
}

std::vector<double> LearnerGroup::SumDoubles(const std::vector<double>& v) {
  if (v.empty()) return v;
  torch::Tensor t = torch::tensor(v, torch::kFloat64);
  AllReduceSum(t, 0);
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}

std::vector<std::string> LearnerGroup::GatherStrings(const std::string& tag, const std::string& mine, double timeout_s) {
  if (config_.rank != 0) {
    const std::string key = tag + "/" + std::to_string(config_.rank);
    try {
      store_->set(key, Bytes(mine));
      store_->get(key);  // a round trip: rank 0's store has it before this rank goes on (and may exit)
    } catch (const std::exception& e) {
      spdlog::warn("learner group: could not hand in {} to rank 0: {}", tag, Brief(e));
    }
    return {mine};
  }
  std::vector<std::string> out(config_.size);
  out[0] = mine;
  for (int r = 1; r < config_.size; ++r) {
    const std::string key = tag + "/" + std::to_string(r);
    try {
      if (AwaitKey(key, ToMs(timeout_s))) {
        out[r] = String(store_->get(key));
        continue;
      }
    } catch (const std::exception&) {
    }
    spdlog::warn("learner group: rank {} did not hand in its {} within {:.0f} s", r, tag, timeout_s);
  }
  return out;
}

}  // namespace macmappo::learner
