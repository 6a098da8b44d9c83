// The runtime sockets over inproc, ipc and tcp.
#include "common/transport.h"

#include "tests/common/net_test_util.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <future>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <thread>

namespace macmappo::common {
namespace {

using std::chrono::milliseconds;

TEST(TransportTest, DerivesThreeEndpointsFromOneAddress) {
  const Endpoints t = DeriveEndpoints("tcp://10.0.0.2:5555");
  EXPECT_EQ(t.rollouts, "tcp://10.0.0.2:5555");
  EXPECT_EQ(t.weights, "tcp://10.0.0.2:5556");
  EXPECT_EQ(t.requests, "tcp://10.0.0.2:5557");
  EXPECT_EQ(DeriveEndpoints("ipc:///tmp/x").weights, "ipc:///tmp/x.pub");
  EXPECT_THROW(DeriveEndpoints("udp://h:1"), std::invalid_argument);
  EXPECT_THROW(DeriveEndpoints("tcp://h"), std::invalid_argument);
  EXPECT_THROW(DeriveEndpoints("tcp://h:65535"), std::invalid_argument);
  EXPECT_THROW(DeriveEndpoints("tcp://h:abc"), std::invalid_argument);
}

// request/reply, push/pull and pub/sub through one learner (its own thread) and one worker
void RoundTrip(const std::string& address) {
  TransportConfig c;
  std::promise<std::string> bound;
  std::atomic<bool> worker_got_broadcast{false};
  auto learner_side = std::async(std::launch::async, [&]() -> std::string {
    LearnerTransport learner(address, c);
    bound.set_value(learner.bound_address());
    // answer one request, take one rollout, then publish until the worker has seen it
    std::string rollout;
    bool answered = false;
    for (int i = 0; i < 400 && rollout.empty(); ++i) {
      const auto in = learner.Poll(milliseconds(25));
      if (in.kind == LearnerTransport::Kind::kRequest) answered = learner.Reply("welcome:" + in.bytes);
      if (in.kind == LearnerTransport::Kind::kWorker) rollout = in.bytes;
    }
    for (int i = 0; i < 400 && !worker_got_broadcast.load(); ++i) {
      learner.Publish("w", "weights-3");
      learner.Poll(milliseconds(10));
    }
    return answered ? rollout : "";
  });
  std::future<std::string> bound_at = bound.get_future();
  ASSERT_EQ(bound_at.wait_for(std::chrono::seconds(30)), std::future_status::ready) << "the learner never bound";
  WorkerTransport worker(bound_at.get(), c);
  const std::optional<std::string> reply = worker.Request("hello", milliseconds(5000));
  ASSERT_TRUE(reply.has_value());
  EXPECT_EQ(*reply, "welcome:hello");
  ASSERT_TRUE(worker.Send("rollout-1"));
  std::optional<std::string> b;
  for (int i = 0; i < 400 && !b; ++i) b = worker.PollBroadcast(milliseconds(10));
  worker_got_broadcast.store(true);
  EXPECT_EQ(learner_side.get(), "rollout-1");
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(*b, "weights-3");
}

TEST(TransportTest, WorksOverInproc) { RoundTrip("inproc://transport-test"); }

TEST(TransportTest, WorksOverIpc) {
  const std::string path = (std::filesystem::temp_directory_path() / ("mm-" + std::to_string(::getpid()))).string();
  RoundTrip("ipc://" + path);
}

TEST(TransportTest, WorksOverTcpLoopback) {
  // port 0: the kernel picks P (P+1 and P+2 free too), held from the moment it is found
  RoundTrip("tcp://127.0.0.1:0");
}

TEST(TransportTest, PortZeroBindsThreeConsecutivePortsAndReportsThem) {
  LearnerTransport learner("tcp://127.0.0.1:0", TransportConfig{});
  const std::string at = learner.bound_address();
  ASSERT_EQ(at.rfind("tcp://127.0.0.1:", 0), 0u) << at;
  const int port = PortOf(at);
  EXPECT_GT(port, 0);
  // all three are taken now: a second learner at the same address cannot bind
  EXPECT_THROW(LearnerTransport(at, TransportConfig{}), std::runtime_error);
  for (int k = 1; k <= 2; ++k) {
    EXPECT_THROW(LearnerTransport("tcp://127.0.0.1:" + std::to_string(port + k), TransportConfig{}),
                 std::runtime_error)
        << "port " << port + k;
  }
  // a worker cannot connect to port 0: it would name no learner
  EXPECT_THROW(WorkerTransport("tcp://127.0.0.1:0", TransportConfig{}), std::invalid_argument);
}

TEST(TransportTest, LearnersClosedAsTheirWorkersLeaveDoNotStallTheSharedContext) {
  // Each learner closes just as its connected worker goes away. A socket monitor left running
  // past its reader would block ZeroMQ's I/O thread on the DISCONNECTED event, and every later
  // learner in this process (one context) would never hear from its workers.
  TransportConfig c;
  for (int i = 0; i < 40; ++i) {
    auto learner = std::make_unique<LearnerTransport>("tcp://127.0.0.1:0", c);
    auto worker = std::make_unique<WorkerTransport>(learner->bound_address(), c);
    ASSERT_TRUE(worker->Send("rollout"));
    ASSERT_TRUE(Eventually([&] { return learner->Poll(milliseconds(1)).kind == LearnerTransport::Kind::kWorker; }));
    learner.reset();
    worker.reset();
  }
  RoundTrip("tcp://127.0.0.1:0");
}

TEST(TransportTest, BindFailureNamesTheEndpoint) {
  TransportConfig c;
  const std::string a = "inproc://twice";
  LearnerTransport first(a, c);
  try {
    LearnerTransport second(a, c);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("inproc://twice"), std::string::npos);
  }
}

TEST(TransportTest, RequestWithoutALearnerTimesOut) {
  WorkerTransport worker("inproc://nobody-home", TransportConfig{});
  EXPECT_FALSE(worker.Request("hi", milliseconds(30)).has_value());
  EXPECT_FALSE(worker.PollBroadcast(milliseconds(10)).has_value());
}

// Connects a raw TCP socket to 127.0.0.1:port; -1 on failure.
int RawConnect(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// A loopback learner whose sockets refuse messages above 4 KiB.
class SmallLimitTest : public ::testing::Test {
 protected:
  static TransportConfig Limited() {
    TransportConfig c;
    c.max_message_bytes = 4096;
    return c;
  }
  // True once the learner's monitors have seen `n` disconnects (within 10 s).
  bool DisconnectsReach(int64_t n) {
    return Eventually([&] {
      learner.Poll(milliseconds(1));
      return learner.stats().disconnects >= n;
    });
  }
  LearnerTransport learner{"tcp://127.0.0.1:0", Limited()};
  const std::string address = learner.bound_address();
  const int port = PortOf(address);
};

TEST_F(SmallLimitTest, AFrameAnnouncingATebibyteIsRefusedFromItsHeader) {

  // a hand-made ZMTP 3.0 peer announces a 1 TiB frame: the learner refuses it from the
  //    header alone (allocating it would abort the process) and closes the connection
  const int fd = RawConnect(port);
  ASSERT_GE(fd, 0);
  const timeval ten_s{10, 0};  // a learner that never hangs up fails the test instead of hanging it
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &ten_s, sizeof(ten_s));
  std::string out(64, '\0');
  out[0] = '\xff';
  out[9] = '\x7f';
  out[10] = 3;  // version 3.0
  std::memcpy(out.data() + 12, "NULL", 4);
  const std::string ready = std::string("\x05READY") + "\x0bSocket-Type" + std::string("\0\0\0\x04", 4) + "PUSH";
  out += std::string("\x04") + static_cast<char>(ready.size()) + ready;
  out += std::string("\x02\x00\x00\x01\x00\x00\x00\x00\x00", 9);  // long frame, 2^40 bytes
  out += "payload that never ends";
  ASSERT_EQ(::send(fd, out.data(), out.size(), MSG_NOSIGNAL), static_cast<ssize_t>(out.size()));
  char buf[256];
  ssize_t n = 0;
  while ((n = ::recv(fd, buf, sizeof(buf), 0)) > 0) {
    learner.Poll(milliseconds(1));  // the learner's greeting, until it hangs up
  }
  const int recv_errno = errno;
  ::close(fd);
  // closed (0), or reset because our unread bytes were still queued: either way it hung up
  EXPECT_TRUE(n == 0 || recv_errno == ECONNRESET) << "the learner did not hang up: " << std::strerror(recv_errno);
  ASSERT_TRUE(DisconnectsReach(1));
}

TEST_F(SmallLimitTest, AWorkerSendingAnOversizedMessageIsDroppedAndTheLearnerGoesOn) {
  // 1. a ZeroMQ worker sends one message above the limit, then one below: the connection is
  //    dropped at the first, so neither arrives
  {
    WorkerTransport big(address, TransportConfig{});
    ASSERT_TRUE(big.Send(std::string(5000, 'x')));
    ASSERT_TRUE(big.Send("small-after-big"));
    ASSERT_TRUE(DisconnectsReach(1));
  }

  // 2. the learner is unharmed: a well-behaved worker gets through, and only its message came
  WorkerTransport worker(address, TransportConfig{});
  ASSERT_TRUE(worker.Send("fine"));
  std::string got;
  ASSERT_TRUE(Eventually([&] {
    const auto in = learner.Poll(milliseconds(1));
    if (in.kind == LearnerTransport::Kind::kWorker) got = in.bytes;
    return !got.empty();
  }));
  EXPECT_EQ(got, "fine");
}

}  // namespace
}  // namespace macmappo::common
