// ZeroMQ sockets of the actor-learner runtime, one class per side, sockets hidden behind pimpls.
// One address names a learner; the three sockets derive from it (DeriveEndpoints):
//   rollouts  workers PUSH -> learner PULL   at the address itself       (tcp://H:P, ipc://X)
//   weights   learner PUB  -> workers SUB    at port P+1 / X.pub
//   requests  workers REQ  -> learner REP    at port P+2 / X.req (config, hello + current weights)
// The learner binds, workers connect. Each object belongs to the thread that created it; all
// share one process-wide ZeroMQ context, so inproc:// works between objects of one process.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace macmappo::common {

// CURVE encryption and authentication (common/curve.h reads the keys). Off when secret_key is
// empty. The learner is the CURVE server: it needs its own pair and the workers' public keys
// (a ZAP handler lets only those in); a worker needs its own pair and the learner's public key.
struct CurveConfig {
  std::string public_key;                 // this side's pair, Z85
  std::string secret_key;
  std::string server_key;                 // worker: the learner's public key
  std::vector<std::string> allowed_keys;  // learner: the workers allowed in
  bool enabled() const { return !secret_key.empty(); }
};

// Socket options, set explicitly on every socket.
struct TransportConfig {
  int send_hwm = 64;             // queued outgoing messages before Send() reports back-pressure
  int recv_hwm = 256;            // queued incoming messages per peer
  int linger_ms = 0;             // never block shutdown on unsent data
  int send_timeout_ms = 1000;    // PUSH / REP / PUB send timeout
  int64_t max_message_bytes = int64_t{256} << 20;  // learner sockets drop peers above this
  CurveConfig curve;

  // Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

// The three endpoints of one learner address.
struct Endpoints {
  std::string rollouts;
  std::string weights;
  std::string requests;
};

// Derives the endpoints from `address` (tcp://HOST:PORT with PORT <= 65533, port 0 meaning
// "any free" for a learner's bind; ipc://PATH or
// inproc://NAME). Throws std::invalid_argument naming the address and what is allowed.
Endpoints DeriveEndpoints(const std::string& address);

// True for a tcp:// address with port 0: a learner binds any free P (with P+1, P+2); a worker
// cannot connect there.
bool IsAnyPortAddress(const std::string& address);

// True for addresses only this machine can reach: ipc://, inproc://, and tcp:// on 127.x.x.x,
// localhost or [::1]. Anything else needs CURVE (or an explicit --insecure).
bool IsLocalAddress(const std::string& address);

// The learner's sockets (bound). With CURVE on, every socket is a CURVE server and only workers
// whose public key is allowed complete a handshake (inproc:// has no handshake: in-process only).
class LearnerTransport {
 public:
  // Binds all three sockets; throws std::runtime_error naming the endpoint when a bind fails.
  // A tcp:// address with port 0 lets the kernel choose: P with P+1 and P+2 free, held from
  // the moment they are found (bound_address() tells which).
  LearnerTransport(const std::string& bind_address, const TransportConfig& config);
  ~LearnerTransport();

  // The address bound: `bind_address`, with port 0 replaced by the port chosen.
  const std::string& bound_address() const;

  enum class Kind { kNone, kWorker, kRequest };
  struct Incoming {
    Kind kind = Kind::kNone;
    std::string bytes;
  };
  // Waits up to `timeout` for one message on the rollout or request socket (requests first).
  // After a kRequest, Reply() must be called before the next request can be received.
  Incoming Poll(std::chrono::milliseconds timeout);
  // Answers the last request; returns false if it could not be sent in time.
  bool Reply(const std::string& bytes);
  // Publishes `bytes` under the one-letter `topic` ("w" weights, "s" stop).
  void Publish(const std::string& topic, const std::string& bytes);

  // What the sockets' monitors and the ZAP handler saw, summed over the three sockets.
  struct Stats {
    int64_t connections = 0;       // peers whose handshake succeeded
    int64_t auth_denied = 0;       // CURVE clients whose key is not on the allow-list
    int64_t handshake_failed = 0;  // peers that failed the handshake otherwise (e.g. a plain
                                   // client against CURVE, or garbage instead of ZMTP)
    int64_t disconnects = 0;       // peers dropped or gone: closed, broke the protocol, or sent a
                                   // message above max_message_bytes (never allocated)
  };
  Stats stats();

 private:
  std::string BindAll(const std::string& bind_address, const Endpoints& ep);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A worker's sockets (connected).
class WorkerTransport {
 public:
  WorkerTransport(const std::string& connect_address, const TransportConfig& config);
  ~WorkerTransport();

  // Sends a request and waits up to `timeout` for its reply; nullopt on timeout (the REQ socket
  // is then recreated, so the next request can go out).
  std::optional<std::string> Request(const std::string& bytes, std::chrono::milliseconds timeout);
  // Queues a worker message; false when the queue stays full for send_timeout_ms.
  bool Send(const std::string& bytes);
  // The same without copying: ZeroMQ takes `bytes` over and frees them once they are on the wire
  // (on false they are gone; encode again to retry).
  // With `wait` false it never blocks: false at once when the queue is full.
  bool Send(std::string&& bytes, bool wait = true);
  // Waits up to `timeout` for a broadcast; nullopt when none came.
  std::optional<std::string> PollBroadcast(std::chrono::milliseconds timeout);
  // From now on, closing waits up to `max_wait` for queued worker messages to go out (the
  // config's linger_ms, 0 by default, drops them at once).
  void SetLinger(std::chrono::milliseconds max_wait);
  // Why the learner's handshakes fail for good ("" while none did): it refused this worker's
  // CURVE key, or one side uses CURVE and the other does not.
  std::string refusal();
  bool refused() { return !refusal().empty(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace macmappo::common
