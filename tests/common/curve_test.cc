// CURVE key files and an authenticated learner: listed workers get in, nobody else does.
#include "common/curve.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>

#include "common/transport.h"
#include "tests/common/net_test_util.h"

namespace macmappo::common {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(CurveKeysTest, KeygenFilesRoundTripAndTheSecretIsPrivate) {
  const fs::path d = TempDir("curve_keys");
  const CurveKeyPair k = GenerateCurveKeyPair();
  EXPECT_EQ(k.public_key.size(), 40u);
  EXPECT_NE(k.public_key, k.secret_key);
  EXPECT_NE(GenerateCurveKeyPair().public_key, k.public_key);
  WriteCurveKeyFiles((d / "w1").string(), k, false);
  struct stat st {};
  ASSERT_EQ(::stat((d / "w1.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  const CurveKeyPair back = ReadCurveSecretFile((d / "w1.key").string());
  EXPECT_EQ(back.public_key, k.public_key);
  EXPECT_EQ(back.secret_key, k.secret_key);
  EXPECT_EQ(ReadCurvePublicFile((d / "w1.pub").string()), k.public_key);
  // the .pub file holds no secret
  std::ifstream pub(d / "w1.pub");
  const std::string text((std::istreambuf_iterator<char>(pub)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find(k.secret_key), std::string::npos);
  EXPECT_THROW(WriteCurveKeyFiles((d / "w1").string(), GenerateCurveKeyPair(), false), std::runtime_error);
  // Z85 uses '#' and '=' too: many pairs, so every character of the alphabet has been through
  for (int i = 0; i < 200; ++i) {
    const CurveKeyPair p = GenerateCurveKeyPair();
    WriteCurveKeyFiles((d / "many").string(), p, true);
    ASSERT_EQ(ReadCurveSecretFile((d / "many.key").string()).secret_key, p.secret_key);
    ASSERT_EQ(ReadCurvePublicFile((d / "many.pub").string()), p.public_key);
  }
  fs::remove(d / "many.key");
  fs::remove(d / "many.pub");
  WriteCurveKeyFiles((d / "w2").string(), GenerateCurveKeyPair(), false);
  EXPECT_EQ(ReadCurveAllowList(d.string()).size(), 2u);
  EXPECT_EQ(ReadCurveAllowList((d / "w1.pub").string()), std::vector<std::string>{k.public_key});
  fs::remove_all(d);
}

TEST(CurveKeysTest, BadKeyFilesAreNamed) {
  const fs::path d = TempDir("curve_bad_keys");
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(d / name) << text;
    return (d / name).string();
  };
  const CurveKeyPair a = GenerateCurveKeyPair(), b = GenerateCurveKeyPair();
  const auto why = [](auto f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  const std::string mixed = write("mixed.key", "public=" + a.public_key + "\nsecret=" + b.secret_key + "\n");
  EXPECT_NE(why([&] { ReadCurveSecretFile(mixed); }).find("does not belong"), std::string::npos);
  const std::string short_key = write("short.pub", "public=abc\n");
  EXPECT_NE(why([&] { ReadCurvePublicFile(short_key); }).find("short.pub"), std::string::npos);
  const std::string no_secret = write("nosecret.key", "public=" + a.public_key + "\n");
  EXPECT_NE(why([&] { ReadCurveSecretFile(no_secret); }).find("secret="), std::string::npos);
  const std::string garbage = write("garbage.pub", "hello world\n");
  EXPECT_NE(why([&] { ReadCurvePublicFile(garbage); }).find("key=value"), std::string::npos);
  EXPECT_NE(why([&] { ReadCurvePublicFile((d / "missing.pub").string()); }).find("cannot be read"),
            std::string::npos);
  fs::remove_all(d / "mixed.key");
  fs::remove_all(d / "nosecret.key");
  const fs::path empty = d / "empty";
  fs::create_directories(empty);
  EXPECT_NE(why([&] { ReadCurveAllowList(empty.string()); }).find("no *.pub"), std::string::npos);
  fs::remove_all(d);
}

TEST(CurveKeysTest, OnlyThisMachinesAddressesAreLocal) {
  for (const char* a : {"ipc:///tmp/x", "inproc://x", "tcp://127.0.0.1:5555", "tcp://127.1.2.3:1",
                        "tcp://localhost:5555", "tcp://[::1]:5555"}) {
    EXPECT_TRUE(IsLocalAddress(a)) << a;
  }
  for (const char* a : {"tcp://0.0.0.0:5555", "tcp://10.0.0.2:5555", "tcp://*:5555", "tcp://learner:5555",
                        "tcp://[::]:5555", "tcp://128.0.0.1:5555"}) {
    EXPECT_FALSE(IsLocalAddress(a)) << a;
  }
}

// A learner thread that answers requests, records what reaches it and publishes weights until
// told to stop.
class CurveLearner {
 public:
  CurveLearner(const std::string& address, const TransportConfig& c) {
    std::promise<std::string> bound;
    auto ready = bound.get_future();
    run_ = std::async(std::launch::async, [this, address, c, &bound] {
      LearnerTransport t(address, c);
      bound.set_value(t.bound_address());
      while (!stop_.load()) {
        const auto in = t.Poll(milliseconds(5));
        if (in.kind == LearnerTransport::Kind::kRequest) t.Reply("welcome:" + in.bytes);
        if (in.kind != LearnerTransport::Kind::kNone) {
          std::lock_guard<std::mutex> lock(mu_);
          received_.push_back(in.bytes);
        }
        t.Publish("w", "weights");
        const LearnerTransport::Stats s = t.stats();
        auth_denied_.store(s.auth_denied);
        handshake_failed_.store(s.handshake_failed);
      }
    });
    // bounded: a learner thread that failed to bind never sets it
    if (ready.wait_for(std::chrono::seconds(30)) == std::future_status::ready) address_ = ready.get();
  }
  // Where it is bound (port 0 resolved).
  const std::string& address() const { return address_; }
  ~CurveLearner() {
    stop_.store(true);
    run_.get();
  }
  std::vector<std::string> received() {
    std::lock_guard<std::mutex> lock(mu_);
    return received_;
  }
  int64_t auth_denied() const { return auth_denied_.load(); }
  int64_t handshake_failed() const { return handshake_failed_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> auth_denied_{0}, handshake_failed_{0};
  std::mutex mu_;
  std::vector<std::string> received_;
  std::future<void> run_;
  std::string address_;
};

TEST(CurveTransportTest, OnlyListedWorkersGetMessagesInOrWeightsOut) {
  const CurveKeyPair server = GenerateCurveKeyPair(), good = GenerateCurveKeyPair(),
                     stranger = GenerateCurveKeyPair();
  TransportConfig lc;
  lc.curve.public_key = server.public_key;
  lc.curve.secret_key = server.secret_key;
  lc.curve.allowed_keys = {good.public_key};
  CurveLearner learner("tcp://127.0.0.1:0", lc);
  const std::string address = learner.address();

  // a worker whose key is not listed, and a plain client without CURVE
  TransportConfig sc;
  sc.curve = {stranger.public_key, stranger.secret_key, server.public_key, {}};
  WorkerTransport unlisted(address, sc);
  WorkerTransport plain(address, TransportConfig{});
  EXPECT_TRUE(unlisted.Send("from-unlisted"));  // queued locally: the pipe never opens
  EXPECT_TRUE(plain.Send("from-plain"));
  EXPECT_FALSE(unlisted.Request("hello-unlisted", milliseconds(200)).has_value());
  EXPECT_FALSE(plain.Request("hello-plain", milliseconds(200)).has_value());
  ASSERT_TRUE(Eventually([&] { return unlisted.refused(); })) << "the unlisted worker learns it was refused";
  EXPECT_NE(unlisted.refusal().find("refused this worker's CURVE key"), std::string::npos);
  ASSERT_TRUE(Eventually([&] { return plain.refused(); }));
  EXPECT_NE(plain.refusal().find("requires CURVE"), std::string::npos);
  ASSERT_TRUE(Eventually([&] { return learner.auth_denied() >= 1 && learner.handshake_failed() >= 1; }));

  // the listed worker: request, rollout and weights all go through
  TransportConfig gc;
  gc.curve = {good.public_key, good.secret_key, server.public_key, {}};
  WorkerTransport worker(address, gc);
  const auto reply = worker.Request("hello-good", milliseconds(5000));
  ASSERT_TRUE(reply.has_value());
  EXPECT_EQ(*reply, "welcome:hello-good");
  ASSERT_TRUE(worker.Send("from-good"));
  std::optional<std::string> w;
  ASSERT_TRUE(Eventually([&] { return (w = worker.PollBroadcast(milliseconds(1))).has_value(); }));
  EXPECT_EQ(*w, "weights");
  ASSERT_TRUE(Eventually([&] { return learner.received().size() >= 2; }));
  // by now the others have had many handshakes refused, and not one message of theirs is in
  EXPECT_FALSE(unlisted.PollBroadcast(milliseconds(50)).has_value());
  EXPECT_FALSE(plain.PollBroadcast(milliseconds(50)).has_value());
  EXPECT_EQ(learner.received(), (std::vector<std::string>{"hello-good", "from-good"}));
}

TEST(CurveTransportTest, BadCurveSettingsAreNamed) {
  const CurveKeyPair k = GenerateCurveKeyPair();
  TransportConfig c;
  c.curve.public_key = k.public_key;
  c.curve.secret_key = k.secret_key;
  // a learner with nobody allowed; a worker without the learner's key; a malformed key
  EXPECT_THROW(LearnerTransport("tcp://127.0.0.1:1", c), std::invalid_argument);
  EXPECT_THROW(WorkerTransport("tcp://127.0.0.1:1", c), std::invalid_argument);
  c.curve.server_key = "not-a-key";
  EXPECT_THROW(WorkerTransport("tcp://127.0.0.1:1", c), std::invalid_argument);
}

}  // namespace
}  // namespace macmappo::common
