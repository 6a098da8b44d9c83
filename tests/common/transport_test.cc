// The runtime sockets over inproc, ipc and tcp.
#include "common/transport.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <future>
#include <unistd.h>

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
  std::promise<void> bound;
  std::atomic<bool> worker_got_broadcast{false};
  auto learner_side = std::async(std::launch::async, [&]() -> std::string {
    LearnerTransport learner(address, c);
    bound.set_value();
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
  bound.get_future().wait();
  WorkerTransport worker(address, c);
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
  // a port range unlikely to be in use; bind failure would throw and fail the test loudly
  RoundTrip("tcp://127.0.0.1:" + std::to_string(30000 + ::getpid() % 20000));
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

}  // namespace
}  // namespace macmappo::common
