// Helpers for tests that use real sockets.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace macmappo::common {

// Polls `done` until it holds or 10 s pass.
template <typename F>
inline bool Eventually(F done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::yield();
  }
  return true;
}

// A loopback TCP port the kernel chose, bound (not listening) for as long as this object lives:
// nobody else can bind it meanwhile, and a connection to it is refused. For "nobody is at this
// address" tests. Learners in tests bind port 0 instead and report the port they got.
class HeldPort {
 public:
  HeldPort() {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof(a);
    if (fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
      port_ = ntohs(a.sin_port);
    }
  }
  ~HeldPort() {
    if (fd_ >= 0) ::close(fd_);
  }
  HeldPort(const HeldPort&) = delete;
  HeldPort& operator=(const HeldPort&) = delete;
  int port() const { return port_; }  // -1 when the kernel gave none
  std::string address() const { return "tcp://127.0.0.1:" + std::to_string(port_); }

 private:
  int fd_ = -1;
  int port_ = -1;
};

// `count` consecutive TCP ports, each free on every address when drawn and held (bound, not
// listening) until Release() or the end of this object: for a program that must be told its ports
// (docker-compose's P..P+2, Slurm's daemons). A port the kernel hands out is no good for that:
// once let go, any connection's own port or another port-0 bind may take it before the program
// binds. These are drawn below the kernel's ephemeral range (ip_local_port_range), where neither
// happens, so between Release() and the program's bind only another explicit bind could take one.
class HeldPortRun {
 public:
  explicit HeldPortRun(int count) {
    const int top = EphemeralLow() - count;  // the run ends below the ephemeral range
    std::mt19937 draw(std::random_device{}());
    std::uniform_int_distribution<int> base(kLowest, top);
    for (int attempt = 0; attempt < 200 && fds_.empty(); ++attempt) {
      const int first = base(draw);
      for (int p = first; p < first + count; ++p) {
        const int fd = BindAny(p);
        if (fd < 0) break;
        fds_.push_back(fd);
      }
      if (static_cast<int>(fds_.size()) == count) {
        first_ = first;
      } else {
        Release();
      }
    }
  }
  ~HeldPortRun() { Release(); }
  HeldPortRun(const HeldPortRun&) = delete;
  HeldPortRun& operator=(const HeldPortRun&) = delete;

  int first() const { return first_; }  // -1 when no free run was found
  // Lets the ports go, for the program that is to bind them next.
  void Release() {
    for (const int fd : fds_) ::close(fd);
    fds_.clear();
  }

 private:
  static constexpr int kLowest = 10000;

  // The first port of the kernel's ephemeral range (32768 when it cannot be read).
  static int EphemeralLow() {
    std::ifstream f("/proc/sys/net/ipv4/ip_local_port_range");
    int low = 32768;
    return (f >> low) && low > kLowest + 100 ? low : 32768;
  }
  // A socket bound to `port` on every address, or -1 when the port is taken.
  static int BindAny(int port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return -1;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    a.sin_port = htons(static_cast<uint16_t>(port));
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0) return fd;
    ::close(fd);
    return -1;
  }

  std::vector<int> fds_;
  int first_ = -1;
};

// The port of a bound tcp:// address ("tcp://127.0.0.1:4321" -> 4321).
inline int PortOf(const std::string& address) { return std::stoi(address.substr(address.rfind(':') + 1)); }

}  // namespace macmappo::common
