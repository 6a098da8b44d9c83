// Runs the built `macmappo` binary and captures its output, for CLI tests.
#pragma once

#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace macmappo::testing {

struct CliResult {
  int exit_code = -1;   // process exit status, or -1 when it did not exit normally
  std::string output;   // stdout and stderr together
};

// Runs `macmappo ARGS` through /bin/sh with stderr merged into stdout.
inline CliResult RunCli(const std::string& args) {
  CliResult r;
  const std::string cmd = std::string(MACMAPPO_CLI_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n = 0;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace macmappo::testing
