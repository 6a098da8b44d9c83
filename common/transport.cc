#include "common/transport.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <zmq.hpp>

#include "common/curve.h"
#include "common/kv.h"

namespace macmappo::common {

void TransportConfig::Validate() const {
  if (send_hwm < 1) throw std::invalid_argument("send_hwm must be >= 1");
  if (recv_hwm < 1) throw std::invalid_argument("recv_hwm must be >= 1");
  if (linger_ms < 0) throw std::invalid_argument("linger_ms must be >= 0");
  if (send_timeout_ms < 0) throw std::invalid_argument("send_timeout_ms must be >= 0");
  if (max_message_bytes < 1024) throw std::invalid_argument("max_message_bytes must be >= 1024");
  if (curve.enabled()) {
    if (!CurveAvailable()) throw std::invalid_argument("CURVE keys were given, but this libzmq has no CURVE");
    CheckZ85Key(curve.public_key, "curve public key");
    CheckZ85Key(curve.secret_key, "curve secret key");
    if (!curve.server_key.empty()) CheckZ85Key(curve.server_key, "the learner's curve public key");
    for (const std::string& k : curve.allowed_keys) CheckZ85Key(k, "allowed worker key");
  }
}

Endpoints DeriveEndpoints(const std::string& address) {
  const auto bad = [&](const std::string& why) {
    throw std::invalid_argument("address '" + address + "': " + why +
                                " (allowed: tcp://HOST:PORT, ipc://PATH, inproc://NAME)");
  };
  if (address.rfind("tcp://", 0) == 0) {
    const size_t colon = address.rfind(':');
    if (colon == std::string::npos || colon < 6) bad("no port");
    const std::string host = address.substr(0, colon);
    const int64_t port = ParseInt("port of " + address, address.substr(colon + 1), 0, 65533);
    return Endpoints{address, host + ":" + std::to_string(port + 1), host + ":" + std::to_string(port + 2)};
  }
  if (address.rfind("ipc://", 0) == 0 || address.rfind("inproc://", 0) == 0) {
    if (address.size() <= 9 && address.rfind("inproc://", 0) == 0) bad("empty name");
    if (address.size() <= 6) bad("empty path");
    return Endpoints{address, address + ".pub", address + ".req"};
  }
  bad("unknown scheme");
  return {};
}

bool IsAnyPortAddress(const std::string& address) {
  return address.rfind("tcp://", 0) == 0 && address.substr(address.rfind(':') + 1) == "0";
}

bool IsLocalAddress(const std::string& address) {
  if (address.rfind("ipc://", 0) == 0 || address.rfind("inproc://", 0) == 0) return true;
  if (address.rfind("tcp://", 0) != 0) return false;
  const std::string host = address.substr(6, address.rfind(':') - 6);
  return host.rfind("127.", 0) == 0 || host == "localhost" || host == "[::1]";
}

namespace {

void SetCommon(zmq::socket_t& s, const TransportConfig& c) {
  s.set(zmq::sockopt::linger, c.linger_ms);
  s.set(zmq::sockopt::sndhwm, c.send_hwm);
  s.set(zmq::sockopt::rcvhwm, c.recv_hwm);
  s.set(zmq::sockopt::sndtimeo, c.send_timeout_ms);
}

void Bind(zmq::socket_t& s, const std::string& ep) {
  try {
    s.bind(ep);
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("cannot bind " + ep + ": " + e.what());
  }
}

// One context per process, so inproc:// endpoints connect across objects.
zmq::context_t& SharedContext() {
  static zmq::context_t ctx{1};
  return ctx;
}

// zmq::poll that treats a signal's interruption (EINTR, e.g. Ctrl-C) as "nothing arrived", so
// the caller's loop sees its stop flag; other errors throw.
void PollNoEintr(zmq::pollitem_t* items, size_t n, std::chrono::milliseconds timeout) {
  try {
    zmq::poll(items, n, timeout);
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    for (size_t i = 0; i < n; ++i) items[i].revents = 0;
  }
}

// A receive without waiting; false when nothing is waiting or a signal interrupted the call
// (EINTR: zmq may process commands inside it, so even a non-blocking call can be interrupted).
bool RecvNoEintr(zmq::socket_t& s, zmq::message_t& m) {
  try {
    return s.recv(m, zmq::recv_flags::dontwait).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

// The next frame of a multi-part message, which arrives whole: a call a signal interrupted is
// made again (bounded: each retry follows a delivered signal).
bool RecvNextFrame(zmq::socket_t& s, zmq::message_t& m) {
  for (int tries = 0; tries < 100; ++tries) {
    if (RecvNoEintr(s, m)) return true;
    if (!s.get(zmq::sockopt::rcvmore)) return false;
  }
  return false;
}

// Sends one frame that must go out (a PUB frame never blocks): a call a signal interrupted sent
// nothing and is made again; other errors throw.
void SendRetryingEintr(zmq::socket_t& s, const std::string& bytes, zmq::send_flags flags) {
  for (int tries = 0;; ++tries) {
    try {
      s.send(zmq::buffer(bytes), flags);
      return;
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR || tries >= 100) throw;
    }
  }
}

std::string ToString(const zmq::message_t& m) { return std::string(static_cast<const char*>(m.data()), m.size()); }

// The process's ZAP handler (RFC 27): a thread answering libzmq's authentication requests on
// inproc://zeromq.zap.01 for every CURVE server socket of this process. Each LearnerTransport
// registers its allow-list under a domain of its own; a request for an unknown domain, another
// mechanism or an unlisted key is refused (status 400).
class ZapHandler {
 public:
  static ZapHandler& Get() {
    static ZapHandler h;
    return h;
  }
  std::string Register(const std::vector<std::string>& z85_keys) {
    std::lock_guard<std::mutex> lock(mu_);
    const std::string domain = "macmappo." + std::to_string(next_domain_++);
    std::set<std::string>& keys = domains_[domain];
    for (const std::string& k : z85_keys) {
      uint8_t raw[32];
      if (zmq_z85_decode(raw, k.c_str()) != nullptr) keys.insert(std::string(reinterpret_cast<char*>(raw), 32));
    }
    return domain;
  }
  void Unregister(const std::string& domain) {
    std::lock_guard<std::mutex> lock(mu_);
    domains_.erase(domain);
  }

 private:
  ZapHandler() : ctx_(SharedContext()), rep_(ctx_, zmq::socket_type::rep) {
    rep_.set(zmq::sockopt::linger, 0);
    rep_.bind("inproc://zeromq.zap.01");
    thread_ = std::thread([this] { Run(); });
  }
  ~ZapHandler() {
    stop_.store(true);
    thread_.join();
  }
  bool Allowed(const std::string& domain, const std::string& mechanism, const std::string& key) {
    std::lock_guard<std::mutex> lock(mu_);
    // libzmq also asks about NULL-mechanism sockets once a handler exists: those are the
    // process's own unauthenticated sockets (a NULL client never reaches a CURVE server's ZAP)
    if (mechanism == "NULL") return true;
    const auto it = domains_.find(domain);
    return mechanism == "CURVE" && it != domains_.end() && it->second.count(key) > 0;
  }
  void Run() {
    while (!stop_.load()) {
      zmq::pollitem_t item{rep_.handle(), 0, ZMQ_POLLIN, 0};
      PollNoEintr(&item, 1, std::chrono::milliseconds(100));
      if (!(item.revents & ZMQ_POLLIN)) continue;
      std::vector<std::string> frames;
      zmq::message_t m;
      do {
        if (!(frames.empty() ? RecvNoEintr(rep_, m) : RecvNextFrame(rep_, m))) break;
        frames.push_back(ToString(m));
      } while (m.more());
      // version, request id, domain, address, routing id, mechanism, credentials...
      const bool ok = frames.size() >= 6 && frames[0] == "1.0" &&
                      Allowed(frames[2], frames[5], frames.size() > 6 ? frames[6] : "");
      const std::string request_id = frames.size() > 1 ? frames[1] : "";
      const std::string reply[] = {"1.0", request_id, ok ? "200" : "400", ok ? "OK" : "key not allowed", "", ""};
      for (size_t i = 0; i < 6; ++i) {
        SendRetryingEintr(rep_, reply[i], i + 1 < 6 ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
    }
  }

  zmq::context_t& ctx_;
  zmq::socket_t rep_;
  std::mutex mu_;
  std::map<std::string, std::set<std::string>> domains_;
  int next_domain_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// A socket's event monitor: libzmq pushes events to an inproc PAIR that Drain() reads. It must
// be destroyed before the socket it watches (declare it after that socket).
class Monitor {
 public:
  Monitor(zmq::context_t& ctx, zmq::socket_t& s) : pair_(ctx, zmq::socket_type::pair), watched_(s.handle()) {
    static std::atomic<int> next{0};
    const std::string ep = "inproc://macmappo.monitor." + std::to_string(::getpid()) + "." + std::to_string(next++);
    const int events = ZMQ_EVENT_HANDSHAKE_SUCCEEDED | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH |
                       ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                       ZMQ_EVENT_DISCONNECTED;
    if (zmq_socket_monitor(s.handle(), ep.c_str(), events) != 0) {
      throw std::runtime_error("cannot monitor a socket: " + std::string(zmq_strerror(zmq_errno())));
    }
    pair_.set(zmq::sockopt::linger, 0);
    pair_.connect(ep);
  }
  // Stops the monitoring before our end closes. Otherwise libzmq's I/O thread blocks forever
  // sending the watched socket's next event (its DISCONNECTED when that socket closes) into a
  // PAIR nobody reads, and every socket of the shared context stops moving data
  // (zeromq/libzmq#3575; seen as a second learner in one process never answering its workers).
  ~Monitor() { zmq_socket_monitor(watched_, nullptr, 0); }
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;
  // Calls f(event, value) for every queued event.
  template <typename F>
  void Drain(F f) {
    zmq::message_t head, addr;
    while (RecvNoEintr(pair_, head)) {
      if (head.more()) (void)RecvNextFrame(pair_, addr);
      if (head.size() < 6) continue;
      uint16_t event = 0;
      uint32_t value = 0;
      std::memcpy(&event, head.data(), 2);
      std::memcpy(&value, static_cast<const char*>(head.data()) + 2, 4);
      f(event, value);
    }
  }

 private:
  zmq::socket_t pair_;
  void* watched_;  // the monitored socket's handle
};

void SetCurveServer(zmq::socket_t& s, const CurveConfig& c, const std::string& domain) {
  s.set(zmq::sockopt::curve_server, true);
  s.set(zmq::sockopt::curve_secretkey, c.secret_key);
  s.set(zmq::sockopt::zap_domain, domain);
}

void SetCurveClient(zmq::socket_t& s, const CurveConfig& c) {
  if (!c.enabled()) return;
  s.set(zmq::sockopt::curve_serverkey, c.server_key);
  s.set(zmq::sockopt::curve_publickey, c.public_key);
  s.set(zmq::sockopt::curve_secretkey, c.secret_key);
}

}  // namespace

struct LearnerTransport::Impl {
  zmq::context_t& ctx = SharedContext();
  std::string zap_domain;  // registered with the ZAP handler while CURVE is on
  zmq::socket_t pull{ctx, zmq::socket_type::pull};
  zmq::socket_t pub{ctx, zmq::socket_type::pub};
  zmq::socket_t rep{ctx, zmq::socket_type::rep};
  std::vector<std::unique_ptr<Monitor>> monitors;
  Stats stats;
  std::string bound;  // the address bound (port 0 resolved)

  ~Impl() {
    if (!zap_domain.empty()) ZapHandler::Get().Unregister(zap_domain);
  }
};

LearnerTransport::LearnerTransport(const std::string& bind_address, const TransportConfig& c)
    : impl_(std::make_unique<Impl>()) {
  c.Validate();
  if (c.curve.enabled() && c.curve.allowed_keys.empty()) {
    throw std::invalid_argument("CURVE is on but no worker key is allowed (give an allow-list)");
  }
  const Endpoints ep = DeriveEndpoints(bind_address);
  if (c.curve.enabled()) impl_->zap_domain = ZapHandler::Get().Register(c.curve.allowed_keys);
  for (zmq::socket_t* s : {&impl_->pull, &impl_->pub, &impl_->rep}) {
    SetCommon(*s, c);
    s->set(zmq::sockopt::maxmsgsize, c.max_message_bytes);
    if (c.curve.enabled()) SetCurveServer(*s, c.curve, impl_->zap_domain);
    impl_->monitors.push_back(std::make_unique<Monitor>(impl_->ctx, *s));
  }
  impl_->bound = BindAll(bind_address, ep);
}

std::string LearnerTransport::BindAll(const std::string& bind_address, const Endpoints& ep) {
  // a fixed address: bind the three sockets where it says
  if (!IsAnyPortAddress(bind_address)) {
    Bind(impl_->pull, ep.rollouts);
    Bind(impl_->pub, ep.weights);
    Bind(impl_->rep, ep.requests);
    return bind_address;
  }
  // port 0: the kernel picks P for the rollouts socket (ZeroMQ's wildcard port), then P+1 and
  // P+2 are bound at once; when either is taken, P is given back and another one is asked for
  const std::string host = bind_address.substr(0, bind_address.rfind(':'));
  constexpr int kTries = 64;
  for (int attempt = 0; attempt < kTries; ++attempt) {
    Bind(impl_->pull, host + ":*");
    const std::string rollouts = impl_->pull.get(zmq::sockopt::last_endpoint);
    const int64_t port = std::stoll(rollouts.substr(rollouts.rfind(':') + 1));
    if (port <= 65533) {
      try {
        impl_->pub.bind(host + ":" + std::to_string(port + 1));
        try {
          impl_->rep.bind(host + ":" + std::to_string(port + 2));
          return host + ":" + std::to_string(port);
        } catch (const zmq::error_t&) {
          impl_->pub.unbind(host + ":" + std::to_string(port + 1));
        }
      } catch (const zmq::error_t&) {
      }
    }
    impl_->pull.unbind(rollouts);
  }
  throw std::runtime_error("cannot bind " + bind_address + ": no free port P with P+1 and P+2 free in " +
                           std::to_string(kTries) + " tries");
}

const std::string& LearnerTransport::bound_address() const { return impl_->bound; }

LearnerTransport::~LearnerTransport() = default;

LearnerTransport::Stats LearnerTransport::stats() {
  for (auto& m : impl_->monitors) {
    m->Drain([&](uint16_t event, uint32_t) {
      switch (event) {
        case ZMQ_EVENT_HANDSHAKE_SUCCEEDED: ++impl_->stats.connections; break;
        case ZMQ_EVENT_HANDSHAKE_FAILED_AUTH: ++impl_->stats.auth_denied; break;
        case ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL:
        case ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL: ++impl_->stats.handshake_failed; break;
        case ZMQ_EVENT_DISCONNECTED: ++impl_->stats.disconnects; break;
        default: break;
      }
    });
  }
  return impl_->stats;
}

LearnerTransport::Incoming LearnerTransport::Poll(std::chrono::milliseconds timeout) {
  zmq::pollitem_t items[] = {{impl_->rep.handle(), 0, ZMQ_POLLIN, 0},
                             {impl_->pull.handle(), 0, ZMQ_POLLIN, 0}};
  Incoming in;
  zmq::message_t m;
  // under load a message is usually waiting: take it without a poll system call, requests first
  if (RecvNoEintr(impl_->rep, m)) {
    in.kind = Kind::kRequest;
    in.bytes = ToString(m);
    return in;
  }
  if (RecvNoEintr(impl_->pull, m)) {
    in.kind = Kind::kWorker;
    in.bytes = ToString(m);
    return in;
  }
  PollNoEintr(items, 2, timeout);
  if ((items[0].revents & ZMQ_POLLIN) && RecvNoEintr(impl_->rep, m)) {
    in.kind = Kind::kRequest;
    in.bytes = ToString(m);
  } else if ((items[1].revents & ZMQ_POLLIN) && RecvNoEintr(impl_->pull, m)) {
    in.kind = Kind::kWorker;
    in.bytes = ToString(m);
  }
  return in;
}

// Sends one frame; false on timeout or when a signal interrupts it (EINTR), other errors throw.
static bool SendNoEintr(zmq::socket_t& s, const std::string& bytes, zmq::send_flags flags) {
  try {
    return s.send(zmq::buffer(bytes), flags).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

bool LearnerTransport::Reply(const std::string& bytes) {
  return SendNoEintr(impl_->rep, bytes, zmq::send_flags::none);
}

void LearnerTransport::Publish(const std::string& topic, const std::string& bytes) {
  SendRetryingEintr(impl_->pub, topic, zmq::send_flags::sndmore);
  SendRetryingEintr(impl_->pub, bytes, zmq::send_flags::none);
}

struct WorkerTransport::Impl {
  zmq::context_t& ctx = SharedContext();
  TransportConfig config;
  Endpoints ep;
  zmq::socket_t push{ctx, zmq::socket_type::push};
  zmq::socket_t sub{ctx, zmq::socket_type::sub};
  std::unique_ptr<zmq::socket_t> req;
  std::unique_ptr<Monitor> push_monitor;
  std::string refusal;

  void NewReq() {
    req = std::make_unique<zmq::socket_t>(ctx, zmq::socket_type::req);
    SetCommon(*req, config);
    SetCurveClient(*req, config.curve);
    req->connect(ep.requests);
  }
};

void WorkerTransport::SetLinger(std::chrono::milliseconds max_wait) {
  impl_->push.set(zmq::sockopt::linger, static_cast<int>(max_wait.count()));
}

WorkerTransport::WorkerTransport(const std::string& connect_address, const TransportConfig& c)
    : impl_(std::make_unique<Impl>()) {
  c.Validate();
  impl_->config = c;
  impl_->ep = DeriveEndpoints(connect_address);
  if (IsAnyPortAddress(connect_address)) {
    throw std::invalid_argument("address '" + connect_address +
                                "': port 0 only binds (any free port); connect to the port the learner logged");
  }
  if (c.curve.enabled() && c.curve.server_key.empty()) {
    throw std::invalid_argument("CURVE is on but the learner's public key is missing");
  }
  SetCommon(impl_->push, c);
  SetCommon(impl_->sub, c);
  SetCurveClient(impl_->push, c.curve);
  SetCurveClient(impl_->sub, c.curve);
  impl_->push_monitor = std::make_unique<Monitor>(impl_->ctx, impl_->push);
  impl_->push.connect(impl_->ep.rollouts);
  impl_->sub.set(zmq::sockopt::subscribe, "");
  impl_->sub.connect(impl_->ep.weights);
  impl_->NewReq();
}

WorkerTransport::~WorkerTransport() = default;

std::optional<std::string> WorkerTransport::Request(const std::string& bytes,
                                                    std::chrono::milliseconds timeout) {
  if (!impl_->req->send(zmq::buffer(bytes), zmq::send_flags::dontwait)) {
    impl_->NewReq();
    return std::nullopt;
  }
  zmq::pollitem_t item{impl_->req->handle(), 0, ZMQ_POLLIN, 0};
  PollNoEintr(&item, 1, timeout);
  zmq::message_t m;
  if ((item.revents & ZMQ_POLLIN) && impl_->req->recv(m, zmq::recv_flags::dontwait)) return ToString(m);
  impl_->NewReq();  // a REQ socket that missed its reply cannot send again
  return std::nullopt;
}

bool WorkerTransport::Send(const std::string& bytes) {
  return SendNoEintr(impl_->push, bytes, zmq::send_flags::none);
}

bool WorkerTransport::Send(std::string&& bytes, bool wait) {
  auto* held = new std::string(std::move(bytes));
  // the message owns `held` from here: ZeroMQ's I/O thread deletes it after sending, and the
  // message's destructor does when the send fails
  zmq::message_t m(held->data(), held->size(), [](void*, void* hint) { delete static_cast<std::string*>(hint); },
                   held);
  try {
    return impl_->push.send(m, wait ? zmq::send_flags::none : zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

std::string WorkerTransport::refusal() {
  impl_->push_monitor->Drain([&](uint16_t event, uint32_t value) {
    if (event == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) {
      impl_->refusal = "the learner refused this worker's CURVE key (put its .pub in the learner's --curve-allow)";
    } else if (event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL && value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH) {
      impl_->refusal = impl_->config.curve.enabled()
                           ? "the learner does not use CURVE, but this worker was given keys"
                           : "the learner requires CURVE (give --curve-secret and --curve-server)";
    }
  });
  return impl_->refusal;
}

std::optional<std::string> WorkerTransport::PollBroadcast(std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{impl_->sub.handle(), 0, ZMQ_POLLIN, 0};
  PollNoEintr(&item, 1, timeout);
  if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
  zmq::message_t topic, body;
  if (!RecvNoEintr(impl_->sub, topic)) return std::nullopt;
  if (!topic.more()) return std::nullopt;
  if (!RecvNextFrame(impl_->sub, body)) return std::nullopt;
  return ToString(body);
}

}  // namespace macmappo::common
