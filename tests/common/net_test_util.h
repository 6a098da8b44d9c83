// Helpers for tests that use real sockets.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>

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

// A loopback port P with P, P+1 and P+2 free right now (asked of the kernel, not guessed).
inline int FreePorts() {
  for (int tries = 0; tries < 100; ++tries) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof(a);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    const int p = ntohs(a.sin_port);
    bool free = p < 65530;
    for (int k = 1; k <= 2 && free; ++k) {
      const int f = ::socket(AF_INET, SOCK_STREAM, 0);
      sockaddr_in b = a;
      b.sin_port = htons(static_cast<uint16_t>(p + k));
      free = ::bind(f, reinterpret_cast<sockaddr*>(&b), sizeof(b)) == 0;
      ::close(f);
    }
    if (free) return p;
  }
  return -1;
}

}  // namespace macmappo::common
