#include "common/transport.h"

#include <cerrno>
#include <stdexcept>
#include <zmq.hpp>

#include "common/kv.h"

namespace macmappo::common {

void TransportConfig::Validate() const {
  if (send_hwm < 1) throw std::invalid_argument("send_hwm must be >= 1");
  if (recv_hwm < 1) throw std::invalid_argument("recv_hwm must be >= 1");
  if (linger_ms < 0) throw std::invalid_argument("linger_ms must be >= 0");
  if (send_timeout_ms < 0) throw std::invalid_argument("send_timeout_ms must be >= 0");
  if (max_message_bytes < 1024) throw std::invalid_argument("max_message_bytes must be >= 1024");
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
    const int64_t port = ParseInt("port of " + address, address.substr(colon + 1), 1, 65533);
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

std::string ToString(const zmq::message_t& m) { return std::string(static_cast<const char*>(m.data()), m.size()); }

}  // namespace

struct LearnerTransport::Impl {
  zmq::context_t& ctx = SharedContext();
  zmq::socket_t pull{ctx, zmq::socket_type::pull};
  zmq::socket_t pub{ctx, zmq::socket_type::pub};
  zmq::socket_t rep{ctx, zmq::socket_type::rep};
};

LearnerTransport::LearnerTransport(const std::string& bind_address, const TransportConfig& c)
    : impl_(std::make_unique<Impl>()) {
  c.Validate();
  const Endpoints ep = DeriveEndpoints(bind_address);
  for (zmq::socket_t* s : {&impl_->pull, &impl_->pub, &impl_->rep}) {
    SetCommon(*s, c);
    s->set(zmq::sockopt::maxmsgsize, c.max_message_bytes);
  }
  Bind(impl_->pull, ep.rollouts);
  Bind(impl_->pub, ep.weights);
  Bind(impl_->rep, ep.requests);
}

LearnerTransport::~LearnerTransport() = default;

LearnerTransport::Incoming LearnerTransport::Poll(std::chrono::milliseconds timeout) {
  zmq::pollitem_t items[] = {{impl_->rep.handle(), 0, ZMQ_POLLIN, 0},
                             {impl_->pull.handle(), 0, ZMQ_POLLIN, 0}};
  Incoming in;
  zmq::message_t m;
  // under load a message is usually waiting: take it without a poll system call, requests first
  if (impl_->rep.recv(m, zmq::recv_flags::dontwait)) {
    in.kind = Kind::kRequest;
    in.bytes = ToString(m);
    return in;
  }
  if (impl_->pull.recv(m, zmq::recv_flags::dontwait)) {
    in.kind = Kind::kWorker;
    in.bytes = ToString(m);
    return in;
  }
  PollNoEintr(items, 2, timeout);
  if ((items[0].revents & ZMQ_POLLIN) && impl_->rep.recv(m, zmq::recv_flags::dontwait)) {
    in.kind = Kind::kRequest;
    in.bytes = ToString(m);
  } else if ((items[1].revents & ZMQ_POLLIN) && impl_->pull.recv(m, zmq::recv_flags::dontwait)) {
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
  impl_->pub.send(zmq::buffer(topic), zmq::send_flags::sndmore);
  impl_->pub.send(zmq::buffer(bytes), zmq::send_flags::none);
}

struct WorkerTransport::Impl {
  zmq::context_t& ctx = SharedContext();
  TransportConfig config;
  Endpoints ep;
  zmq::socket_t push{ctx, zmq::socket_type::push};
  zmq::socket_t sub{ctx, zmq::socket_type::sub};
  std::unique_ptr<zmq::socket_t> req;

  void NewReq() {
    req = std::make_unique<zmq::socket_t>(ctx, zmq::socket_type::req);
    SetCommon(*req, config);
    req->connect(ep.requests);
  }
};

WorkerTransport::WorkerTransport(const std::string& connect_address, const TransportConfig& c)
    : impl_(std::make_unique<Impl>()) {
  c.Validate();
  impl_->config = c;
  impl_->ep = DeriveEndpoints(connect_address);
  SetCommon(impl_->push, c);
  SetCommon(impl_->sub, c);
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

bool WorkerTransport::Send(std::string&& bytes) {
  auto* held = new std::string(std::move(bytes));
  // the message owns `held` from here: ZeroMQ's I/O thread deletes it after sending, and the
  // message's destructor does when the send fails
  zmq::message_t m(held->data(), held->size(), [](void*, void* hint) { delete static_cast<std::string*>(hint); },
                   held);
  try {
    return impl_->push.send(m, zmq::send_flags::none).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

std::optional<std::string> WorkerTransport::PollBroadcast(std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{impl_->sub.handle(), 0, ZMQ_POLLIN, 0};
  PollNoEintr(&item, 1, timeout);
  if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
  zmq::message_t topic, body;
  if (!impl_->sub.recv(topic, zmq::recv_flags::dontwait)) return std::nullopt;
  if (!topic.more()) return std::nullopt;
  if (!impl_->sub.recv(body, zmq::recv_flags::dontwait)) return std::nullopt;
  return ToString(body);
}

}  // namespace macmappo::common
