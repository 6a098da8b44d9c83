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

namespace macmappo::common {

// Socket options, set explicitly on every socket.
struct TransportConfig {
  int send_hwm = 64;             // queued outgoing messages before Send() reports back-pressure
  int recv_hwm = 256;            // queued incoming messages per peer
  int linger_ms = 0;             // never block shutdown on unsent data
  int send_timeout_ms = 1000;    // PUSH / REP / PUB send timeout
  int64_t max_message_bytes = int64_t{256} << 20;  // learner sockets drop peers above this

  // Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

// The three endpoints of one learner address.
struct Endpoints {
  std::string rollouts;
  std::string weights;
  std::string requests;
};

// Derives the endpoints from `address` (tcp://HOST:PORT with PORT <= 65533, ipc://PATH or
// inproc://NAME). Throws std::invalid_argument naming the address and what is allowed.
Endpoints DeriveEndpoints(const std::string& address);

// The learner's sockets (bound).
class LearnerTransport {
 public:
  // Binds all three sockets; throws std::runtime_error naming the endpoint when a bind fails.
  LearnerTransport(const std::string& bind_address, const TransportConfig& config);
  ~LearnerTransport();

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

 private:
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
  bool Send(std::string&& bytes);
  // Waits up to `timeout` for a broadcast; nullopt when none came.
  std::optional<std::string> PollBroadcast(std::chrono::milliseconds timeout);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace macmappo::common
