#include "common/stop_signal.h"

#include <signal.h>

namespace macmappo::common {
namespace {

void OnSignal(int) { g_stop.store(true); }

}  // namespace

std::atomic<bool> g_stop{false};

void InstallSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace macmappo::common
