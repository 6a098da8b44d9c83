// The process-wide stop flag every long-running command polls (learner loops, workers, the host
// launcher), set by SIGINT / SIGTERM.
#pragma once

#include <atomic>

namespace macmappo::common {

// Set by SIGINT / SIGTERM once InstallSignalHandlers ran.
extern std::atomic<bool> g_stop;

// Routes SIGINT and SIGTERM to g_stop (no other effect).
void InstallSignalHandlers();

}  // namespace macmappo::common
